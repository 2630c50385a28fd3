//! Reading linear-RGB EXR files and the comparisons of docs/scene-conventions.md
//! (section 7): RMSE, per-channel means, RMSE of 8 x 8 block averages.

use exr::prelude::*;

/// A linear RGB image, row-major, top row first.
#[derive(Clone, Debug)]
pub struct Rgb {
    pub width: usize,
    pub height: usize,
    pub data: Vec<[f32; 3]>,
}

impl Rgb {
    pub fn read(path: &std::path::Path) -> Rgb {
        let img = read_first_rgba_layer_from_file(
            path,
            |res, _| {
                let (w, h) = (res.width(), res.height());
                (w, h, vec![[0f32; 3]; w * h])
            },
            |(w, _, data), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                data[pos.y() * *w + pos.x()] = [r, g, b];
            },
        )
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
        let (width, height, data) = img.layer_data.channel_data.pixels;
        Rgb {
            width,
            height,
            data,
        }
    }

    pub fn at(&self, x: usize, y: usize) -> [f32; 3] {
        self.data[y * self.width + x]
    }

    pub fn channel_means(&self) -> [f64; 3] {
        let mut m = [0f64; 3];
        for p in &self.data {
            for c in 0..3 {
                m[c] += p[c] as f64;
            }
        }
        m.map(|v| v / self.data.len() as f64)
    }

    /// Averages over `k` x `k` blocks (the size must divide evenly).
    pub fn block_average(&self, k: usize) -> Rgb {
        assert!(self.width.is_multiple_of(k) && self.height.is_multiple_of(k));
        let (w, h) = (self.width / k, self.height / k);
        let mut data = vec![[0f32; 3]; w * h];
        for y in 0..self.height {
            for x in 0..self.width {
                let p = self.at(x, y);
                let d = &mut data[(y / k) * w + x / k];
                for c in 0..3 {
                    d[c] += p[c] / (k * k) as f32;
                }
            }
        }
        Rgb {
            width: w,
            height: h,
            data,
        }
    }

    /// Per-pixel average of two images of the same size.
    pub fn average(&self, other: &Rgb) -> Rgb {
        Rgb {
            width: self.width,
            height: self.height,
            data: self
                .data
                .iter()
                .zip(&other.data)
                .map(|(a, b)| {
                    [
                        0.5 * (a[0] + b[0]),
                        0.5 * (a[1] + b[1]),
                        0.5 * (a[2] + b[2]),
                    ]
                })
                .collect(),
        }
    }
}

/// The differences of two images of one size, pixel by pixel and channel
/// by channel.
fn differences<'a>(a: &'a Rgb, b: &'a Rgb) -> impl Iterator<Item = f64> + 'a {
    assert_eq!(
        (a.width, a.height),
        (b.width, b.height),
        "image sizes differ"
    );
    a.data
        .iter()
        .zip(&b.data)
        .flat_map(|(p, q)| (0..3).map(move |c| p[c] as f64 - q[c] as f64))
}

/// Root-mean-square difference over all pixels and channels.
pub fn rmse(a: &Rgb, b: &Rgb) -> f64 {
    (differences(a, b).map(|d| d * d).sum::<f64>() / (3 * a.data.len()) as f64).sqrt()
}

/// Mean absolute difference over all pixels and channels: unlike the RMSE
/// it is not ruled by a few firefly blocks, so its spread between seeds is
/// small and a local bias shows in it linearly.
pub fn mae(a: &Rgb, b: &Rgb) -> f64 {
    differences(a, b).map(f64::abs).sum::<f64>() / (3 * a.data.len()) as f64
}
