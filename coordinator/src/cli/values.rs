//! The value parsers of the flags: each names what is wrong with a value
//! (clap adds the flag). Their `Result<_, String>` is what clap takes.

use std::path::PathBuf;

/// The longest time a flag takes, in seconds (some 31.7 years): a
/// `Duration` holds it, where `1e300` panicked on the conversion.
pub const MAX_SECONDS: f64 = 1e9;

pub(super) fn positive_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= MAX_SECONDS => Ok(v),
        _ => Err(format!("{s:?} is not a number of seconds in (0, 1e9]")),
    }
}

/// Lengths the flags take, in metres: the workers trace in f32 and
/// square radii, so a length and its square must be normal f32 numbers
/// (1e39 was inf there, 1e-50 zero).
const LENGTHS: std::ops::RangeInclusive<f64> = 1e-15..=1e15;

pub(super) fn positive_metres(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if LENGTHS.contains(&v) => Ok(v),
        _ => Err(format!("{s:?} is not a length in [1e-15, 1e15] metres")),
    }
}

/// A path that ends in `.exr`: the PNG preview and the error maps go
/// beside it with its stem, so `x.png` would have been overwritten by
/// its own preview.
pub(super) fn exr_path(s: &str) -> Result<PathBuf, String> {
    let p = PathBuf::from(s);
    match p.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("exr") => Ok(p),
        _ => Err(format!(
            "{s:?} is not an EXR path: the output ends in .exr, and its PNG preview is written beside it"
        )),
    }
}

/// A radius in footprints, in (0, 10^4]: past that the largest radius
/// holds every region anyway.
pub(super) fn positive_footprints(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 1e4 => Ok(v),
        _ => Err(format!("{s:?} is not a number of footprints in (0, 10000]")),
    }
}

/// A square number of eye rays a pixel, 1 to 64: the pixel's strata are
/// a k x k grid.
pub(super) fn square_samples(s: &str) -> Result<u32, String> {
    let k: u32 = s
        .parse()
        .map_err(|_| format!("{s:?} is not a whole number of samples"))?;
    let i = k.isqrt();
    match k {
        0 => Err("0 samples: give at least 1".into()),
        65.. => Err(format!("{k} is more than 64 samples a pixel")),
        _ if i * i == k => Ok(k),
        _ => Err(format!(
            "{k} is not a square: the strata are a k x k grid of the pixel (try {} or {})",
            i * i,
            (i + 1) * (i + 1)
        )),
    }
}

pub(super) fn finite_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("{s:?} is not a finite time in seconds")),
    }
}

pub(super) fn non_negative_metres(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v == 0.0 || LENGTHS.contains(&v) => Ok(v),
        _ => Err(format!(
            "{s:?} is not 0 or a length in [1e-15, 1e15] metres"
        )),
    }
}

pub(super) fn cache_quality(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 10.0 => Ok(v),
        _ => Err(format!("{s:?} is not an error bound a in (0, 10]")),
    }
}

pub(super) fn non_negative_fraction(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("{s:?} is not a finite number >= 0")),
    }
}

pub(super) fn positive_fraction(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("{s:?} is not a positive number")),
    }
}

pub(super) fn unit_half_open(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 1.0 => Ok(v),
        _ => Err(format!("{s:?} is not a number in (0, 1]")),
    }
}

pub(super) fn unit_open(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v < 1.0 => Ok(v),
        _ => Err(format!("{s:?} is not a number strictly between 0 and 1")),
    }
}
