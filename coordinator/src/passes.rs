//! pt and pm to a time budget: passes of growing sample counts, each with
//! a seed of its own (so each is independent), averaged by samples. A pass
//! is sized so the total grows by about sqrt(2), and the last is cut to
//! what the budget has room for at the rate so far. Each pm pass traces
//! new photon maps, so its map noise averages out too; its kernel bias
//! does not. Used by `sppm render --time-limit` and `sppm bench accuracy`.

use crate::output::Image;
use std::time::Instant;

/// Passes grow the total sample count by this factor.
pub const PASS_GROWTH: f64 = std::f64::consts::SQRT_2;

/// The seed of pass `pass` of a render of seed `seed`: far from the small
/// seeds references are rendered with (a pass that repeated a reference
/// pass's samples would be correlated with it).
pub fn pass_seed(seed: u64, pass: u64) -> u64 {
    (seed ^ 0xB5AD_4ECE_DA1C_E2A9)
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(pass)
}

/// The passes so far and their samples-weighted sum.
pub struct Passes {
    start: Instant,
    budget: f64,
    max_spp: u64,
    /// Samples a pixel so far, and passes.
    pub spp: u64,
    pub passes: u64,
    acc: Vec<f64>,
    width: u32,
    height: u32,
}

impl Passes {
    /// Passes of a `width` x `height` image for `budget` seconds from now,
    /// and at most `max_spp` samples a pixel.
    pub fn new(budget: f64, max_spp: u64, width: u32, height: u32) -> Passes {
        Passes {
            start: Instant::now(),
            budget,
            max_spp,
            spp: 0,
            passes: 0,
            acc: vec![0.0; width as usize * height as usize * 3],
            width,
            height,
        }
    }

    /// Seconds since the first pass started.
    pub fn elapsed(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// The next pass's samples a pixel, or `None` once the budget or the
    /// samples are spent (the first pass always runs: 1 sample).
    pub fn next(&self) -> Option<u32> {
        let t = self.elapsed();
        let left = self.budget - t;
        if self.spp >= self.max_spp || (self.spp > 0 && left <= 0.0) {
            return None;
        }
        let mut k = ((self.spp as f64 * PASS_GROWTH).ceil() as u64)
            .saturating_sub(self.spp)
            .max(1);
        if self.spp > 0 {
            let fits = (left * self.spp as f64 / t) as u64;
            if fits == 0 {
                return None;
            }
            k = k.min(fits);
        }
        Some(k.min(self.max_spp - self.spp).min(u32::MAX as u64) as u32)
    }

    /// Adds pass `img` of `k` samples a pixel.
    pub fn add(&mut self, img: &Image, k: u32) {
        for (s, &v) in self.acc.iter_mut().zip(&img.rgb) {
            *s += v as f64 * k as f64;
        }
        self.spp += k as u64;
        self.passes += 1;
    }

    /// The mean of the passes so far.
    pub fn mean(&self) -> Image {
        let mut mean = Image::new(self.width, self.height);
        let n = self.spp.max(1) as f64;
        for (o, s) in mean.rgb.iter_mut().zip(&self.acc) {
            *o = (s / n) as f32;
        }
        mean
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The samples stop at the bound, and the mean weighs passes by them.
    #[test]
    fn passes_stop_at_the_samples_and_weigh_by_them() {
        let mut p = Passes::new(1e9, 5, 1, 1);
        let mut img = Image::new(1, 1);
        let mut ks = Vec::new();
        while let Some(k) = p.next() {
            img.rgb = vec![ks.len() as f32; 3];
            p.add(&img, k);
            ks.push(k);
        }
        assert_eq!(ks.iter().map(|&k| k as u64).sum::<u64>(), 5);
        assert_eq!(ks, [1, 1, 1, 2]);
        let expect: f32 = ks
            .iter()
            .enumerate()
            .map(|(i, &k)| i as f32 * k as f32)
            .sum::<f32>()
            / 5.0;
        assert_eq!(p.mean().rgb[0], expect);
        // A spent budget still runs the first pass, then no more.
        let mut q = Passes::new(0.0, 100, 1, 1);
        assert_eq!(q.next(), Some(1));
        q.add(&img, 1);
        assert_eq!(q.next(), None);
    }
}
