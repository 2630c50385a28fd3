//! `sppm bench model --error-ratios ...`: the time to a given error for a
//! cluster (issue 43, item 4), from the weak-scaling iteration of
//! [`super::model`] and terms measured here:
//!
//! - the error at equal photons of iterations s times the default photons
//!   (the region count), over the default iterations' error: r(s), at
//!   the s `benches/photons-per-iteration.sh` ran, interpolated in log s
//!   between them and never used outside them;
//! - the error's fall with photons at the default iterations, E ~ P^-gamma;
//! - what a big iteration's eye rays cost (`sppm bench scaling --eye-rays K
//!   --eye-points J` against K = J = 1): core-seconds of one more Ld ray a
//!   pixel over the image (each worker traces only its own rows' Ld, so
//!   1/N of them) and of one more visible point a pixel (every worker
//!   traces every point), and core-seconds a photon spends on each point
//!   of a region past the first.
//!
//! A render of N workers of P cores, p photons a core, has iterations of
//! s = N P p / regions times the default (`settings::radius_steps`), so S =
//! round(s) steps of the reduction, K = `cli::default_eye_rays` eye rays and J =
//! `cli::default_eye_points(S)` points a pixel, as `sppm render` sets them.
//! To reach a given error it needs r(s)^(1/gamma) times the photons the
//! default iterations need, in iterations of
//!
//!   T = (t_cam + (J - 1) t_point + (K - 1) t_ray / N) / P
//!       + max(p (t_photon + (J - 1) t_deposit), D(N)) + t_radii + t_take + t_merge
//!
//! seconds (the other terms as in [`super::model`]), so its time to the
//! error is proportional to T r(s)^(1/gamma) / (N P p). For each N the
//! model takes the p (a power of two, 2^10 to 2^24) with the least time
//! whose s is within the measured range, and the efficiency is the one
//! worker's best time over N times N's best.

use super::model::{Row, Shape, Terms};

/// The measured terms of the error and of the eye rays.
#[derive(Clone, Debug, PartialEq)]
pub struct ErrorTerms {
    /// (s, r(s)), s increasing, the first (1, 1).
    pub ratios: Vec<(f64, f64)>,
    pub gamma: f64,
    /// Core-seconds of one more Ld ray a pixel over the image.
    pub ray: f64,
    /// Core-seconds of one more visible point a pixel over the image.
    pub point: f64,
    /// Core-seconds a photon spends on each point of a region past the first.
    pub deposit: f64,
}

/// One worker count at its best photons a core.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeRow {
    pub workers: usize,
    pub photons_per_core: u64,
    /// The iteration's size in default iterations, and its eye rays.
    pub size: f64,
    pub eye_rays: u32,
    pub eye_points: u32,
    pub seconds_per_iteration: f64,
    /// r(s)^(1/gamma): photons needed over the default iterations'.
    pub photons_needed: f64,
    /// Seconds to the error per photon the default iterations need.
    pub seconds_per_needed_photon: f64,
    pub efficiency: f64,
}

/// r(s), interpolated in log s between the measured sizes; `None` outside.
pub fn ratio(e: &ErrorTerms, s: f64) -> Option<f64> {
    let r = &e.ratios;
    let (first, last) = (r.first()?, r.last()?);
    if !(first.0..=last.0).contains(&s) {
        return None;
    }
    let i = r.windows(2).position(|w| s <= w[1].0)?;
    let ((s0, r0), (s1, r1)) = (r[i], r[i + 1]);
    let f = (s.ln() - s0.ln()) / (s1.ln() - s0.ln());
    Some((r0.ln() + f * (r1.ln() - r0.ln())).exp())
}

/// `workers` at `photons_per_core`: the iteration, its size and eye rays,
/// and its seconds per needed photon; `None` where its size is not measured.
fn candidate(
    workers: usize,
    photons_per_core: u64,
    (t, s, e): (&Terms, &Shape, &ErrorTerms),
) -> Option<TimeRow> {
    let regions = t.regions;
    let shape = Shape {
        photons_per_core,
        ..s.clone()
    };
    let cores = s.cores as f64;
    let photons = workers as f64 * cores * photons_per_core as f64;
    let size = photons / regions;
    let r = ratio(e, size)?;
    let steps = crate::settings::radius_steps(photons as u64, regions as u64);
    let j = crate::cli::default_eye_points(steps);
    let k = crate::cli::default_eye_rays(steps, j);
    let base: Row = super::model::iteration(workers, t, &shape);
    let camera =
        (t.camera + (j - 1) as f64 * e.point + (k - 1) as f64 * e.ray / workers as f64) / cores;
    let trace = photons_per_core as f64 * (t.photon + (j - 1) as f64 * e.deposit);
    let seconds = camera + trace.max(base.dispatch) + base.radii + base.take + base.merge;
    let needed = r.powf(1.0 / e.gamma);
    Some(TimeRow {
        workers,
        photons_per_core,
        size,
        eye_rays: k,
        eye_points: j,
        seconds_per_iteration: seconds,
        photons_needed: needed,
        seconds_per_needed_photon: seconds * needed / photons,
        efficiency: 1.0,
    })
}

/// The best photons a core for each of `counts`, and the efficiencies.
pub fn time_to_error((t, s, e): (&Terms, &Shape, &ErrorTerms), counts: &[usize]) -> Vec<TimeRow> {
    let best = |n: usize| {
        (10..=24)
            .filter_map(|b| candidate(n, 1u64 << b, (t, s, e)))
            .min_by(|a, b| {
                a.seconds_per_needed_photon
                    .total_cmp(&b.seconds_per_needed_photon)
            })
    };
    let one = best(1);
    counts
        .iter()
        .filter_map(|&n| {
            let mut r = best(n)?;
            r.efficiency = one.as_ref().map_or(0.0, |o| {
                o.seconds_per_needed_photon / (n as f64 * r.seconds_per_needed_photon)
            });
            Some(r)
        })
        .collect()
}

/// `S:R,S:R,...` as the ratios, checked: S >= 1 increasing from 1 with
/// R = 1, every R > 0 and finite.
pub fn parse_ratios(text: &str) -> Result<Vec<(f64, f64)>, String> {
    let pairs = text
        .split(',')
        .map(|p| {
            let (a, b) = p
                .split_once(':')
                .ok_or(format!("{p:?} is not SIZE:RATIO"))?;
            let n = |v: &str| {
                v.trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite() && *x > 0.0)
                    .ok_or(format!("{v:?} in {p:?} is not a number > 0"))
            };
            Ok((n(a)?, n(b)?))
        })
        .collect::<Result<Vec<_>, String>>()?;
    if pairs.first() != Some(&(1.0, 1.0)) {
        return Err("the first pair must be 1:1 (the default iterations)".into());
    }
    if pairs.len() < 2 || !pairs.windows(2).all(|w| w[0].0 < w[1].0) {
        return Err("give at least two sizes, in increasing order".into());
    }
    Ok(pairs)
}

/// `sppm bench model`'s time to error, with `--error-ratios`: the terms,
/// a row per worker count, and `time-to-error.csv` in `--out`.
pub fn report(
    a: &crate::cli::ModelArgs,
    (t, s): (&Terms, &Shape),
    counts: &[usize],
    say: &mut dyn FnMut(String),
) -> Result<(), super::BenchError> {
    let (Some(text), Some(gamma), Some(ray), Some(point), Some(deposit)) = (
        &a.error_ratios,
        a.error_exponent,
        a.eye_ray_ms,
        a.eye_point_ms,
        a.deposit_ns,
    ) else {
        return Ok(());
    };
    let ratios =
        parse_ratios(text).map_err(|e| super::BenchError::Usage(format!("--error-ratios: {e}")))?;
    let e = ErrorTerms {
        ratios,
        gamma,
        ray: ray * 1e-3,
        point: point * 1e-3,
        deposit: deposit * 1e-9,
    };
    say(format!(
        "sppm: the time to a given error, each count at its best photons a core (2^10 to 2^24) within the measured sizes {}; E ~ photons^-{gamma}; an eye ray {ray} ms and a point {point} ms of a core over the image, {deposit} ns a photon a point",
        text
    ));
    say(format!(
        "{:>8} {:>10} {:>7} {:>5} {:>5} {:>8} {:>8} {:>6}",
        "workers", "ph/core", "size", "rays", "pts", "s/iter", "photons", "eff"
    ));
    let rows = time_to_error((t, s, &e), counts);
    let mut csv = String::from(
        "workers,photons_per_core,size,eye_rays,eye_points,seconds_per_iteration,photons_needed,seconds_per_needed_photon,efficiency\n",
    );
    for r in &rows {
        say(format!(
            "{:>8} {:>10} {:>7.1} {:>5} {:>5} {:>8.3} {:>8.3} {:>6.2}",
            r.workers,
            r.photons_per_core,
            r.size,
            r.eye_rays,
            r.eye_points,
            r.seconds_per_iteration,
            r.photons_needed,
            r.efficiency
        ));
        csv += &format!(
            "{},{},{:.3},{},{},{:.5},{:.4},{:.6e},{:.4}\n",
            r.workers,
            r.photons_per_core,
            r.size,
            r.eye_rays,
            r.eye_points,
            r.seconds_per_iteration,
            r.photons_needed,
            r.seconds_per_needed_photon,
            r.efficiency
        );
    }
    if let Some(dir) = &a.out {
        let path = dir.join("time-to-error.csv");
        std::fs::write(&path, csv)
            .map_err(|e| crate::output::FileError::new(&path, "cannot write", e))?;
        say(format!("sppm: wrote {}", path.display()));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn terms() -> (Terms, Shape, ErrorTerms) {
        let t = Terms {
            camera: 0.4,
            ..super::super::model::tests::measured()
        };
        let s = Shape {
            coordinator_fan_in: 1,
            stripes: 16,
            ..super::super::model::tests::shape()
        };
        let e = ErrorTerms {
            ratios: vec![(1.0, 1.0), (4.0, 1.1), (64.0, 1.2)],
            gamma: 0.5,
            ray: 0.3,
            point: 0.35,
            deposit: 1e-6,
        };
        (t, s, e)
    }

    #[test]
    fn the_ratio_is_interpolated_in_log_size_and_not_past_the_measured() {
        let e = terms().2;
        assert_eq!(ratio(&e, 1.0), Some(1.0));
        assert!((ratio(&e, 2.0).unwrap() - 1.1f64.sqrt()).abs() < 1e-12);
        assert!((ratio(&e, 64.0).unwrap() - 1.2).abs() < 1e-12);
        assert_eq!(ratio(&e, 0.5), None);
        assert_eq!(ratio(&e, 65.0), None);
    }

    /// One candidate's terms by hand: 4 workers of 16 cores, 2^16 photons
    /// a core, 2^20 regions: s = 4, 4 eye rays, 1 point.
    #[test]
    fn a_candidate_adds_its_eye_rays_and_points() {
        let (mut t, s, e) = terms();
        t.regions = (1u64 << 20) as f64;
        let c = candidate(4, 1 << 16, (&t, &s, &e)).unwrap();
        assert_eq!((c.size, c.eye_rays, c.eye_points), (4.0, 4, 1));
        let base = super::super::model::iteration(4, &t, &s);
        let camera = (0.4 + 3.0 * 0.3 / 4.0) / 16.0;
        let trace = 65536.0 * 4e-6;
        let want = camera + trace + base.radii + base.take + base.merge;
        assert!((c.seconds_per_iteration - want).abs() < 1e-12);
        assert!((c.photons_needed - 1.1f64.powi(2)).abs() < 1e-12);
        // Past the measured sizes: no candidate.
        assert_eq!(candidate(4096, 1 << 16, (&t, &s, &e)), None);
    }

    /// One worker's efficiency is 1; each count takes its best photons a
    /// core, and an error that grows with the size costs efficiency.
    #[test]
    fn each_count_takes_its_best_photons_a_core() {
        let (t, s, e) = terms();
        let rows = time_to_error((&t, &s, &e), &[1, 16, 64]);
        assert_eq!(rows.len(), 3);
        assert!((rows[0].efficiency - 1.0).abs() < 1e-12);
        for r in &rows {
            for b in 10..=24 {
                if let Some(c) = candidate(r.workers, 1 << b, (&t, &s, &e)) {
                    assert!(c.seconds_per_needed_photon >= r.seconds_per_needed_photon);
                }
            }
        }
        let flat = ErrorTerms {
            ratios: vec![(1.0, 1.0), (4.0, 1.0), (64.0, 1.0)],
            ..e.clone()
        };
        let flat_rows = time_to_error((&t, &s, &flat), &[1, 16, 64]);
        assert!(flat_rows[2].efficiency >= rows[2].efficiency);
    }

    #[test]
    fn ratios_are_read_and_checked() {
        assert_eq!(
            parse_ratios("1:1,4:1.15").unwrap(),
            vec![(1.0, 1.0), (4.0, 1.15)]
        );
        assert!(parse_ratios("4:1.1").unwrap_err().contains("1:1"));
        assert!(parse_ratios("1:1,4:x").unwrap_err().contains("\"x\""));
        assert!(
            parse_ratios("1:1,4:1,2:1")
                .unwrap_err()
                .contains("increasing")
        );
        assert!(parse_ratios("1:1,4").unwrap_err().contains("SIZE:RATIO"));
    }
}
