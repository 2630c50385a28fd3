//! `sppm compare`: an image against a reference, with the measures of the
//! docs/scene-conventions.md (section 7).

use crate::output::{Image, WriteError};
use std::path::Path;

/// Why images could not be compared or averaged.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    #[error("{path}: cannot read: {message}")]
    Read { path: String, message: String },
    #[error(transparent)]
    File(#[from] crate::output::FileError),
    #[error("{0}")]
    Sizes(String),
    #[error("no images to average")]
    NoImages,
    #[error("a variance needs at least two images")]
    TooFew,
    #[error(transparent)]
    Write(#[from] WriteError),
}

/// Reads a linear RGB EXR (the first RGBA layer; alpha ignored).
pub fn read_exr(path: &Path) -> Result<Image, CompareError> {
    let img = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |res, _| Image::new(res.width() as u32, res.height() as u32),
        |img: &mut Image, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
            let i = (pos.y() * img.width as usize + pos.x()) * 3;
            img.rgb[i..i + 3].copy_from_slice(&[r, g, b]);
        },
    )
    .map_err(|e| CompareError::Read {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    Ok(img.layer_data.channel_data.pixels)
}

/// The pixel-wise mean of `images` (all of one size), in f64.
pub fn average(images: &[Image]) -> Result<Image, CompareError> {
    let first = images.first().ok_or(CompareError::NoImages)?;
    let mut sum = vec![0f64; first.rgb.len()];
    for (k, img) in images.iter().enumerate() {
        if (img.width, img.height) != (first.width, first.height) {
            return Err(CompareError::Sizes(format!(
                "image {} is {}x{}, the first {}x{}",
                k + 1,
                img.width,
                img.height,
                first.width,
                first.height
            )));
        }
        for (s, &v) in sum.iter_mut().zip(&img.rgb) {
            *s += v as f64;
        }
    }
    let mut out = Image::new(first.width, first.height);
    for (o, s) in out.rgb.iter_mut().zip(sum) {
        *o = (s / images.len() as f64) as f32;
    }
    Ok(out)
}

/// The variance of the pixel-wise mean of `images` (at least two, all of
/// one size, independent passes): the sample variance over the passes
/// divided by their number.
pub fn variance_of_mean(images: &[Image]) -> Result<Image, CompareError> {
    if images.len() < 2 {
        return Err(CompareError::TooFew);
    }
    let mean = average(images)?;
    let n = images.len() as f64;
    let mut out = Image::new(mean.width, mean.height);
    for (i, o) in out.rgb.iter_mut().enumerate() {
        let m = mean.rgb[i] as f64;
        let ss: f64 = images
            .iter()
            .map(|img| (img.rgb[i] as f64 - m).powi(2))
            .sum();
        *o = (ss / (n - 1.0) / n) as f32;
    }
    Ok(out)
}

/// The comparison figures.
#[derive(Clone, Debug)]
pub struct Comparison {
    pub rmse: f64,
    pub relative_rmse: f64,
    pub means: [f64; 3],
    pub reference_means: [f64; 3],
    /// RMSE of 8 x 8 block averages, and relative to the reference's mean.
    pub block_rmse: f64,
    pub relative_block_rmse: f64,
}

/// Block averages of `k` x `k` pixels, and whether each block is wholly kept.
fn block_average(img: &Image, k: usize, keep: &[bool]) -> (Vec<f64>, Vec<bool>) {
    let (bw, bh) = (img.width as usize / k, img.height as usize / k);
    let mut out = vec![0.0; bw * bh * 3];
    let mut whole = vec![true; bw * bh];
    for y in 0..bh * k {
        for x in 0..bw * k {
            let p = y * img.width as usize + x;
            let b = (y / k) * bw + x / k;
            whole[b] &= keep[p];
            for c in 0..3 {
                out[b * 3 + c] += img.rgb[p * 3 + c] as f64 / (k * k) as f64;
            }
        }
    }
    (out, whole)
}

/// RMSE over the pixels (of 3 values each) with `keep` set.
fn rmse(a: &[f64], b: &[f64], keep: &[bool]) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for ((pa, pb), _) in a
        .chunks_exact(3)
        .zip(b.chunks_exact(3))
        .zip(keep)
        .filter(|(_, k)| **k)
    {
        sum += pa
            .iter()
            .zip(pb)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f64>();
        n += 3;
    }
    (sum / n.max(1) as f64).sqrt()
}

/// The figures over every pixel.
pub fn compare(img: &Image, reference: &Image) -> Result<Comparison, CompareError> {
    let keep = vec![true; reference.width as usize * reference.height as usize];
    compare_masked(img, reference, &keep)
}

/// The pixels to keep when those near a bright reference value are left
/// out: a pixel goes if any reference value in its 3 x 3 neighbourhood
/// exceeds `above` (an emitter seen directly, with its anti-aliased edge).
pub fn mask_above(reference: &Image, above: f64) -> Vec<bool> {
    let (w, h) = (reference.width as i64, reference.height as i64);
    let bright: Vec<bool> = reference
        .rgb
        .chunks_exact(3)
        .map(|p| p.iter().any(|&v| v as f64 > above))
        .collect();
    let mut keep = vec![true; bright.len()];
    for y in 0..h {
        for x in 0..w {
            let near = (-1..=1).any(|dy| {
                (-1..=1).any(|dx| {
                    let (u, v) = (x + dx, y + dy);
                    u >= 0 && v >= 0 && u < w && v < h && bright[(v * w + u) as usize]
                })
            });
            keep[(y * w + x) as usize] = !near;
        }
    }
    keep
}

/// The figures over the pixels with `keep` set (and the 8 x 8 blocks made
/// wholly of them); means and the relative figures are over those too.
pub fn compare_masked(
    img: &Image,
    reference: &Image,
    keep: &[bool],
) -> Result<Comparison, CompareError> {
    if (img.width, img.height) != (reference.width, reference.height) {
        return Err(CompareError::Sizes(format!(
            "sizes differ: {}x{} against the reference's {}x{}",
            img.width, img.height, reference.width, reference.height
        )));
    }
    let a: Vec<f64> = img.rgb.iter().map(|&v| v as f64).collect();
    let b: Vec<f64> = reference.rgb.iter().map(|&v| v as f64).collect();
    let kept = keep.iter().filter(|k| **k).count().max(1) as f64;
    let means = |v: &[f64]| {
        let mut m = [0.0; 3];
        for (p, _) in v.chunks_exact(3).zip(keep).filter(|(_, k)| **k) {
            for c in 0..3 {
                m[c] += p[c] / kept;
            }
        }
        m
    };
    let (ma, mb) = (means(&a), means(&b));
    let mean_ref = (mb[0] + mb[1] + mb[2]) / 3.0;
    let rm = rmse(&a, &b, keep);
    let (ba, whole) = block_average(img, 8, keep);
    let (bb, _) = block_average(reference, 8, keep);
    let block = rmse(&ba, &bb, &whole);
    Ok(Comparison {
        rmse: rm,
        relative_rmse: rm / mean_ref,
        means: ma,
        reference_means: mb,
        block_rmse: block,
        relative_block_rmse: block / mean_ref,
    })
}

/// The kept pixels that hold the most squared error (over the three
/// channels), most first: `(index, squared error)` of at most `n` of them,
/// and the squared error of all kept pixels. Where an image's error sits:
/// a few rare bright hits, or everywhere.
pub fn worst_pixels(
    img: &Image,
    reference: &Image,
    keep: &[bool],
    n: usize,
) -> (Vec<(usize, f64)>, f64) {
    let mut e: Vec<(usize, f64)> = keep
        .iter()
        .enumerate()
        .filter(|(_, k)| **k)
        .map(|(i, _)| {
            let d = (0..3)
                .map(|c| (img.rgb[i * 3 + c] as f64 - reference.rgb[i * 3 + c] as f64).powi(2));
            (i, d.sum())
        })
        .collect();
    let total = e.iter().map(|x| x.1).sum();
    e.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    e.truncate(n);
    (e, total)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn averages_pixel_by_pixel_and_names_a_size_mismatch() {
        let mut a = Image::new(1, 1);
        a.rgb = vec![1.0, 2.0, 3.0];
        let mut b = Image::new(1, 1);
        b.rgb = vec![3.0, 2.0, 1.0];
        assert_eq!(average(&[a.clone(), b]).unwrap().rgb, vec![2.0, 2.0, 2.0]);
        assert!(
            average(&[a, Image::new(2, 1)])
                .unwrap_err()
                .to_string()
                .contains("image 2 is 2x1")
        );
        assert!(average(&[]).is_err());
        // Two passes 1 and 3: sample variance 2, of their mean 1.
        let mut c = Image::new(1, 1);
        c.rgb = vec![1.0, 1.0, 1.0];
        let mut d = Image::new(1, 1);
        d.rgb = vec![3.0, 1.0, 1.0];
        assert_eq!(
            variance_of_mean(&[c.clone(), d]).unwrap().rgb,
            vec![1.0, 0.0, 0.0]
        );
        assert!(variance_of_mean(&[c]).is_err());
    }

    #[test]
    fn the_worst_pixels_come_first_with_the_total() {
        let r = Image::new(3, 1);
        let mut img = r.clone();
        img.rgb = vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 2.0, 0.0];
        let (w, total) = worst_pixels(&img, &r, &[true; 3], 2);
        assert_eq!(w, vec![(2, 8.0), (0, 1.0)]);
        assert_eq!(total, 9.0);
        let (w, total) = worst_pixels(&img, &r, &[true, true, false], 5);
        assert_eq!((w, total), (vec![(0, 1.0), (1, 0.0)], 1.0));
    }

    #[test]
    fn a_bright_pixel_and_its_neighbours_are_left_out() {
        let mut r = Image::new(4, 4);
        r.rgb.iter_mut().for_each(|v| *v = 1.0);
        r.rgb[(5 * 3) + 1] = 100.0; // pixel (1, 1), green
        let keep = mask_above(&r, 10.0);
        let gone: Vec<usize> = (0..16).filter(|&p| !keep[p]).collect();
        assert_eq!(gone, vec![0, 1, 2, 4, 5, 6, 8, 9, 10]);
        // An image wrong only on the left-out pixels compares as exact.
        let mut img = r.clone();
        img.rgb[0] = 7.0;
        img.rgb[5 * 3 + 1] = 0.0;
        let c = compare_masked(&img, &r, &keep).unwrap();
        assert_eq!(c.rmse, 0.0);
        assert!(
            c.means.iter().all(|m| (m - 1.0).abs() < 1e-12),
            "{:?}",
            c.means
        );
        assert!(compare(&img, &r).unwrap().rmse > 1.0);
    }
}
