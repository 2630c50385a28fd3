//! `sppm compare`: an image against a reference, with the measures of the
//! scene conventions (section 7).

use crate::output::Image;
use std::path::Path;

/// Reads a linear RGB EXR (the first RGBA layer; alpha ignored).
pub fn read_exr(path: &Path) -> Result<Image, String> {
    let img = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |res, _| Image::new(res.width() as u32, res.height() as u32),
        |img: &mut Image, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
            let i = (pos.y() * img.width as usize + pos.x()) * 3;
            img.rgb[i..i + 3].copy_from_slice(&[r, g, b]);
        },
    )
    .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    Ok(img.layer_data.channel_data.pixels)
}

/// The pixel-wise mean of `images` (all of one size), in f64.
pub fn average(images: &[Image]) -> Result<Image, String> {
    let first = images.first().ok_or("no images to average")?;
    let mut sum = vec![0f64; first.rgb.len()];
    for (k, img) in images.iter().enumerate() {
        if (img.width, img.height) != (first.width, first.height) {
            return Err(format!(
                "image {} is {}x{}, the first {}x{}",
                k + 1,
                img.width,
                img.height,
                first.width,
                first.height
            ));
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

fn block_average(img: &Image, k: usize) -> Vec<f64> {
    let (bw, bh) = (img.width as usize / k, img.height as usize / k);
    let mut out = vec![0.0; bw * bh * 3];
    for y in 0..bh * k {
        for x in 0..bw * k {
            for c in 0..3 {
                out[((y / k) * bw + x / k) * 3 + c] +=
                    img.rgb[(y * img.width as usize + x) * 3 + c] as f64 / (k * k) as f64;
            }
        }
    }
    out
}

fn rmse(a: &[f64], b: &[f64]) -> f64 {
    (a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>() / a.len().max(1) as f64).sqrt()
}

pub fn compare(img: &Image, reference: &Image) -> Result<Comparison, String> {
    if (img.width, img.height) != (reference.width, reference.height) {
        return Err(format!(
            "sizes differ: {}x{} against the reference's {}x{}",
            img.width, img.height, reference.width, reference.height
        ));
    }
    let a: Vec<f64> = img.rgb.iter().map(|&v| v as f64).collect();
    let b: Vec<f64> = reference.rgb.iter().map(|&v| v as f64).collect();
    let means = |v: &[f64]| {
        let mut m = [0.0; 3];
        for p in v.chunks_exact(3) {
            for c in 0..3 {
                m[c] += p[c] / (v.len() / 3) as f64;
            }
        }
        m
    };
    let (ma, mb) = (means(&a), means(&b));
    let mean_ref = (mb[0] + mb[1] + mb[2]) / 3.0;
    let rm = rmse(&a, &b);
    let block = rmse(&block_average(img, 8), &block_average(reference, 8));
    Ok(Comparison {
        rmse: rm,
        relative_rmse: rm / mean_ref,
        means: ma,
        reference_means: mb,
        block_rmse: block,
        relative_block_rmse: block / mean_ref,
    })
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
                .contains("image 2 is 2x1")
        );
        assert!(average(&[]).is_err());
    }
}
