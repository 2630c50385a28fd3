//! Counter-based random numbers and the warps that turn them into samples.
//!
//! Every random number is a pure function of `(seed, purpose, indices,
//! draw)`: a [`Stream`] is keyed by the first three and counts its draws, so
//! no generator is ever shared between pixels, paths or threads, and a sample
//! can be replayed in any order.

mod qmc;
mod warp;

pub use qmc::{
    CAMERA_DIMS, EXTRA_CAMERA_DIMS, EYE_CAMERA_DIMS, EYE_LIGHT_DIMS, LIGHT_DIMS, PIXEL_GROUP,
    PixelDims, SOBOL_DIMS, SOBOL_GROUP, Sampler, SobolPhoton, SobolPixel,
};
pub use warp::*;

/// What a stream of random numbers is for; part of every stream's key so
/// that two purposes never share numbers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Purpose {
    /// One camera path of the path tracer: `(pixel, sample)`.
    PathTracer = 1,
    /// The camera path of SPPM/PPM: `(iteration, pixel)`.
    SppmCamera = 2,
    /// One photon path: `(iteration, photon index)`.
    Photon = 3,
    /// Light samples of SPPM/PPM's direct light: `(iteration, pixel)`.
    SppmLight = 4,
    /// The shutter time of an iteration: `(iteration, 0)`.
    Shutter = 5,
    /// One photon of classic photon mapping's maps: `(0, photon index)`.
    PmPhoton = 6,
    /// A camera sample of classic photon mapping: `(pixel, sample)`.
    PmCamera = 7,
    /// Its light samples: `(pixel, sample)`.
    PmLight = 8,
    /// Its final-gather rays: `(pixel, sample)`.
    PmGather = 9,
    /// An irradiance-cache candidate's camera path and gather: `(pixel, 0 or 1)`.
    PmCache = 10,
    /// One more camera ray of SPPM/PPM along the mirrors and glass a pixel
    /// sees: `(iteration, pixel * 256 + ray)`.
    SppmLdPath = 11,
    /// Eye ray k of an SPPM region's iteration (`--eye-rays` over 1): its
    /// camera path `(iteration, pixel * 256 + k)`.
    SppmEyeRay = 12,
    /// Its light samples: `(iteration, pixel * 256 + k)`.
    SppmEyeLight = 13,
    /// A photon chain's own numbers (`--photon-sampler adaptive`): its
    /// mutations and the dimensions a mutated path draws past the ones it
    /// had, `(iteration, chain)`.
    PhotonChain = 14,
    /// The uniform photons that look for a chain's first visible state
    /// before its first step: `(iteration, chain * 2^24 + try)`.
    PhotonChainStart = 15,
    /// A camera sample of the denoiser's guides (`--aovs`): `(pixel, sample)`.
    Aov = 16,
    /// The chains of a pixel's 3 x 3 grid of test rays, fixed for the
    /// render (`integrators::sppm::chain_paths`): `(0, pixel * 64 + chain)`.
    SppmPixelTest = 17,
}

/// A finaliser with full avalanche (the `splitmix64` / murmur3 mixer).
#[inline(always)]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A stream of uniform numbers keyed by `(seed, purpose, a, b)`.
#[derive(Clone, Copy, Debug)]
pub struct Stream {
    key: u64,
    draw: u64,
}

impl Stream {
    pub fn new(seed: u64, purpose: Purpose, a: u64, b: u64) -> Self {
        let mut key = mix64(seed ^ 0x9e37_79b9_7f4a_7c15);
        key = mix64(key ^ (purpose as u64).wrapping_mul(0xd6e8_feb8_6659_fd93));
        key = mix64(key ^ a.wrapping_mul(0xa076_1d64_78bd_642f));
        key = mix64(key ^ b.wrapping_mul(0xe703_7ed1_a0b4_28db));
        Stream { key, draw: 0 }
    }

    #[inline(always)]
    pub fn next_u64(&mut self) -> u64 {
        self.draw += 1;
        mix64(
            self.key
                .wrapping_add(self.draw.wrapping_mul(0x9e37_79b9_7f4a_7c15)),
        )
    }

    /// Uniform in [0, 1): the top 24 bits, so the value is exact in f32 and
    /// never rounds up to 1.
    #[inline(always)]
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    #[inline(always)]
    pub fn next_2d(&mut self) -> glam::Vec2 {
        glam::Vec2::new(self.next_f32(), self.next_f32())
    }
}

/// A discrete distribution over items in proportion to non-negative weights
/// (a cumulative table searched by bisection).
#[derive(Clone, Debug, Default)]
pub struct Distribution1D {
    cdf: Vec<f64>,
    total: f64,
}

impl Distribution1D {
    /// `None` when no weight is positive (nothing can be chosen).
    pub fn new(weights: &[f64]) -> Option<Self> {
        let mut cdf = Vec::with_capacity(weights.len());
        let mut total = 0.0;
        for &w in weights {
            total += if w.is_finite() && w > 0.0 { w } else { 0.0 };
            cdf.push(total);
        }
        (total > 0.0).then_some(Distribution1D { cdf, total })
    }

    pub fn len(&self) -> usize {
        self.cdf.len()
    }

    /// The sum of the (positive, finite) weights.
    pub fn total(&self) -> f64 {
        self.total
    }

    pub fn is_empty(&self) -> bool {
        self.cdf.is_empty()
    }

    /// The item for `u` in [0, 1) and its probability.
    pub fn sample(&self, u: f32) -> (usize, f32) {
        let target = u as f64 * self.total;
        let i = self
            .cdf
            .partition_point(|&c| c <= target)
            .min(self.cdf.len() - 1);
        (i, self.pmf(i))
    }

    pub fn pmf(&self, i: usize) -> f32 {
        let lo = if i == 0 { 0.0 } else { self.cdf[i - 1] };
        ((self.cdf[i] - lo) / self.total) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_pure_functions_of_their_key() {
        let mut a = Stream::new(7, Purpose::PathTracer, 3, 4);
        let mut b = Stream::new(7, Purpose::PathTracer, 3, 4);
        let xs: Vec<f32> = (0..8).map(|_| a.next_f32()).collect();
        let ys: Vec<f32> = (0..8).map(|_| b.next_f32()).collect();
        assert_eq!(xs, ys);
        let mut c = Stream::new(7, Purpose::PathTracer, 4, 3);
        assert_ne!(xs[0], c.next_f32());
    }

    #[test]
    fn uniform_moments() {
        let mut s = Stream::new(1, Purpose::PathTracer, 0, 0);
        let n = 200_000;
        let (mut m1, mut m2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let u = s.next_f32() as f64;
            assert!((0.0..1.0).contains(&u));
            m1 += u;
            m2 += u * u;
        }
        m1 /= n as f64;
        m2 /= n as f64;
        // Standard errors are 0.29/sqrt(n) = 6.5e-4 and 0.3/sqrt(n); 5 sigma.
        assert!((m1 - 0.5).abs() < 3.3e-3, "mean {m1}");
        assert!((m2 - 1.0 / 3.0).abs() < 3.4e-3, "second moment {m2}");
    }

    #[test]
    fn distribution_follows_weights() {
        let d = Distribution1D::new(&[1.0, 0.0, 3.0]).unwrap();
        assert_eq!(d.sample(0.0).0, 0);
        assert_eq!(d.sample(0.2).0, 0);
        assert_eq!(d.sample(0.25).0, 2);
        assert_eq!(d.sample(0.999).0, 2);
        assert!((d.pmf(2) - 0.75).abs() < 1e-7);
        assert_eq!(d.pmf(1), 0.0);
        assert!(Distribution1D::new(&[0.0, f64::NAN]).is_none());
    }
}
