//! Where a sampled path draws its numbers ([`Sampler`]): a hash
//! [`Stream`], or for photons ([`SobolPhoton`]) the first dimensions of an
//! Owen-scrambled Sobol sequence (Burley 2020, the `sobol_burley` crate)
//! and the photon's stream after them, as pbrt-v4's SPPM draws its photons
//! from its sampler indexed by the photon.
//!
//! A photon's numbers stay a pure function of `(seed, iteration, index)`:
//! photon `k` of an iteration is point `k mod 2^16` of the sequence
//! scrambled by `(seed, iteration, k / 2^16)` (2^16 is the crate's longest
//! sequence). Each group of 2^16 photons is so an independent randomized
//! quasi-Monte Carlo estimate: the photons of a group are stratified, the
//! iterations stay independent of each other, and the error estimate,
//! which reads the spread of the iterations' estimates, stays valid.

use super::{Stream, mix64};
use glam::Vec2;

/// A source of uniform numbers in [0, 1), drawn in order.
pub trait Sampler {
    fn next_f32(&mut self) -> f32;

    #[inline(always)]
    fn next_2d(&mut self) -> Vec2 {
        let x = self.next_f32();
        Vec2::new(x, self.next_f32())
    }
}

impl Sampler for Stream {
    #[inline(always)]
    fn next_f32(&mut self) -> f32 {
        Stream::next_f32(self)
    }
}

/// Dimensions of a photon path drawn from the sequence: the emission's 6
/// (light, position, direction, side) and the first 6 bounces' 4 each
/// (lobe, direction, roulette). Deeper bounces draw from the stream.
pub const SOBOL_DIMS: u32 = 6 + 6 * 4;
/// Photons that share one scramble: the length of the crate's sequence.
pub const SOBOL_GROUP: u64 = 1 << 16;

/// A photon's numbers: its first [`SOBOL_DIMS`] from the scrambled Sobol
/// sequence, the rest from its stream.
#[derive(Clone, Copy, Debug)]
pub struct SobolPhoton {
    index: u32,
    scramble: u32,
    dim: u32,
    rest: Stream,
}

impl SobolPhoton {
    /// Photon `k` of `iteration`, with `rest` for the dimensions past the
    /// sequence's.
    pub fn new(seed: u64, iteration: u64, k: u64, rest: Stream) -> Self {
        let group = k / SOBOL_GROUP;
        let scramble = mix64(mix64(mix64(seed ^ 0x005b_0b01) ^ iteration) ^ group) as u32;
        SobolPhoton {
            index: (k % SOBOL_GROUP) as u32,
            scramble,
            dim: 0,
            rest,
        }
    }
}

impl Sampler for SobolPhoton {
    #[inline(always)]
    fn next_f32(&mut self) -> f32 {
        if self.dim < SOBOL_DIMS {
            let u = sobol_burley::sample(self.index, self.dim, self.scramble);
            self.dim += 1;
            // [0, 1) as the stream's: never 1 whatever the crate rounds to.
            u.min(1.0 - f32::EPSILON / 2.0)
        } else {
            self.rest.next_f32()
        }
    }
}

/// Where each draw of a pixel's sampler comes from ([`SobolPixel`]): a
/// (sequence, dimension) pair. Each 2D sample has a sequence of its own,
/// scrambled and shuffled by its own seed, and takes its dimensions 0 and
/// 1 (which the Sobol construction makes a (0, 2)-sequence), as Burley
/// (2020) pads dimensions: the dimensions of one sequence past the first
/// two are stratified far less well together.
pub type PixelDims = &'static [(u64, u32)];
/// The camera sample: the position in the pixel, then the lens point.
pub const CAMERA_DIMS: PixelDims = &[(0, 0), (0, 1), (1, 0), (1, 1)];
/// The first light sample: the light's choice, then the point on it (the
/// point the pair of dimensions 0 and 1).
pub const LIGHT_DIMS: PixelDims = &[(2, 2), (2, 0), (2, 1)];
/// The camera samples of a pixel's further rays along mirrors and glass
/// (`--specular-paths`): sequences of their own, indexed by `iteration *
/// (paths - 1) + ray - 1`, so that these rays over the whole render are
/// one stratified set.
pub const EXTRA_CAMERA_DIMS: PixelDims = &[(3, 0), (3, 1), (4, 0), (4, 1)];
/// The camera sample and first light sample of a pixel's eye rays that
/// leave no visible point (`--eye-rays` past `--eye-points`): sequences
/// of their own, indexed by `iteration * (rays - points) + ray - points`,
/// so that these rays over the render are one stratified set, and the
/// rays that leave points (the pixel's first sequences, indexed by
/// `iteration * points + ray`) another.
pub const EYE_CAMERA_DIMS: PixelDims = &[(5, 0), (5, 1), (6, 0), (6, 1)];
pub const EYE_LIGHT_DIMS: PixelDims = &[(7, 2), (7, 0), (7, 1)];
/// Iterations that share one scramble: the length of the crate's sequence.
pub const PIXEL_GROUP: u64 = 1 << 16;

/// One pixel's (or PPM stratum's) numbers of one iteration, for
/// `--camera-sampler sobol`: draw k is dimension `dims[k].1` of point
/// `iteration mod 2^16` of the Owen-scrambled, shuffled Sobol sequence
/// seeded by `(seed, pixel, iteration / 2^16, dims[k].0)`; past `dims`,
/// `rest`. A pixel's camera samples over its iterations are so stratified,
/// as pbrt-v4's samplers stratify a pixel's samples; its own seeds
/// decorrelate it from its neighbours. The iterations of a pixel are then
/// not independent: the error estimate, which reads their spread,
/// overstates the noise of their mean (it stays a bound, a looser one).
#[derive(Clone, Copy, Debug)]
pub struct SobolPixel {
    index: u32,
    key: u64,
    dims: PixelDims,
    next: usize,
    rest: Stream,
}

impl SobolPixel {
    pub fn new(seed: u64, pixel: u64, iteration: u64, dims: PixelDims, rest: Stream) -> Self {
        let group = iteration / PIXEL_GROUP;
        SobolPixel {
            index: (iteration % PIXEL_GROUP) as u32,
            key: mix64(mix64(mix64(seed ^ 0x00ca_3e1a) ^ pixel) ^ group),
            dims,
            next: 0,
            rest,
        }
    }
}

impl Sampler for SobolPixel {
    #[inline(always)]
    fn next_f32(&mut self) -> f32 {
        match self.dims.get(self.next) {
            Some(&(sequence, dim)) => {
                self.next += 1;
                let scramble = mix64(self.key ^ sequence) as u32;
                let u = sobol_burley::sample(self.index, dim, scramble);
                u.min(1.0 - f32::EPSILON / 2.0)
            }
            None => self.rest.next_f32(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Purpose;

    fn photon(seed: u64, iteration: u64, k: u64) -> SobolPhoton {
        SobolPhoton::new(
            seed,
            iteration,
            k,
            Stream::new(seed, Purpose::Photon, iteration, k),
        )
    }

    /// Empty cells of a 64 x 64 grid under 4,096 points of dimensions
    /// `(d0, d1)` drawn by `draw(k)`.
    fn empty(d0: usize, d1: usize, mut draw: impl FnMut(u64) -> Vec<f32>) -> usize {
        let mut cells = vec![0u32; 64 * 64];
        for k in 0..4096 {
            let u = draw(k);
            cells[(u[d1] * 64.0) as usize * 64 + (u[d0] * 64.0) as usize] += 1;
        }
        cells.iter().filter(|&&c| c == 0).count()
    }

    /// The emission's and the first bounce's pairs of a group's first 4,096
    /// photons fill a 64 x 64 grid: under a tenth of the cells that
    /// independent numbers leave empty (about 1/e of them) stay empty. Two
    /// iterations, two seeds and two groups are scrambled apart; past the
    /// sequence's dimensions the numbers are the stream's.
    #[test]
    fn a_group_is_stratified_and_groups_and_iterations_are_apart() {
        for (d0, d1) in [(1, 2), (3, 4), (7, 8)] {
            let sobol = empty(d0, d1, |k| {
                let mut p = photon(7, 3, k);
                (0..=d1).map(|_| p.next_f32()).collect()
            });
            let independent = empty(d0, d1, |k| {
                let mut s = Stream::new(7, Purpose::Photon, 3, k);
                (0..=d1).map(|_| s.next_f32()).collect()
            });
            assert!(independent > 1200, "{independent}");
            assert!(
                sobol * 10 < independent,
                "dimensions {d0}, {d1}: {sobol} empty"
            );
        }
        let first = |seed, iteration, k| photon(seed, iteration, k).next_f32();
        assert_ne!(first(7, 3, 5), first(7, 4, 5));
        assert_ne!(first(7, 3, 5), first(8, 3, 5));
        assert_ne!(first(7, 3, 5), first(7, 3, 5 + SOBOL_GROUP));
        assert_eq!(first(7, 3, 5), first(7, 3, 5));
        let mut p = photon(7, 3, 9);
        let mut s = Stream::new(7, Purpose::Photon, 3, 9);
        for _ in 0..SOBOL_DIMS {
            p.next_f32();
        }
        assert_eq!(p.next_f32(), s.next_f32());
    }

    /// A pixel's positions in the pixel over its first 4,096 iterations
    /// put one point in each cell of a 64 x 64 grid (dimensions 0 and 1
    /// of a sequence are a (0, 2)-sequence), and so do its lens points and
    /// its points on the light; the pairs are of sequences apart (the
    /// position and the lens point together fill the grid as independent
    /// numbers would); pixels, seeds and groups of 2^16 iterations are
    /// scrambled apart; past its dimensions a sampler draws its stream.
    #[test]
    fn a_pixel_s_iterations_are_stratified() {
        let pixel = |seed, p, it, dims| {
            let rest = Stream::new(seed, Purpose::SppmCamera, it, p);
            SobolPixel::new(seed, p, it, dims, rest)
        };
        let draws = |dims| {
            move |it| {
                let mut p = pixel(7, 11, it, dims);
                (0..4).map(|_| p.next_f32()).collect::<Vec<f32>>()
            }
        };
        for (dims, d0, d1) in [(CAMERA_DIMS, 0, 1), (CAMERA_DIMS, 2, 3), (LIGHT_DIMS, 1, 2)] {
            assert_eq!(empty(d0, d1, draws(dims)), 0, "{dims:?} {d0} {d1}");
        }
        let across = empty(1, 2, draws(CAMERA_DIMS));
        assert!((1300..1700).contains(&across), "{across} empty");
        let first = |seed, p, it| pixel(seed, p, it, CAMERA_DIMS).next_f32();
        assert_ne!(first(7, 11, 3), first(7, 12, 3));
        assert_ne!(first(7, 11, 3), first(8, 11, 3));
        assert_ne!(first(7, 11, 3), first(7, 11, 3 + PIXEL_GROUP));
        let mut p = pixel(7, 11, 3, CAMERA_DIMS);
        let mut s = Stream::new(7, Purpose::SppmCamera, 3, 11);
        for _ in CAMERA_DIMS {
            p.next_f32();
        }
        assert_eq!(p.next_f32(), s.next_f32());
    }
}
