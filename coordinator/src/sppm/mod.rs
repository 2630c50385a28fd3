//! The SPPM region statistics (docs/design.md, step 4): per pixel the photon count
//! N, squared radius R2, flux tau and direct light Ld, all f64, merged once
//! per iteration from the exact integer sums of the workers' partials.

pub mod camera;
pub mod checkpoint;
pub mod error;
pub mod partial;
pub mod photons;
pub mod run;
pub mod sampler;
pub mod share;

pub use partial::{CheckedPartial, IterationSums};
use rayon::prelude::*;
use sppm_proto::iteration::FluxUnit;

use crate::output::Image;

/// One region's progressive statistics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Region {
    /// Accumulated (fractional) photon count N.
    pub n: f64,
    /// Squared radius R^2.
    pub r2: f64,
    /// Accumulated, radius-corrected flux tau (RGB).
    pub tau: [f64; 3],
}

/// The most steps of the radius reduction one iteration counts for
/// ([`merge`]'s `steps`; `--radius-photons`): an iteration of more photons
/// than this many steps' worth shrinks the radii as this many would.
pub const MAX_RADIUS_STEPS: u32 = 1024;

/// The progressive radius reduction of Hachisuka & Jensen (2009, eqs. 4-6;
/// SPPM section 3.2), for one region that received `m` photons carrying
/// flux `phi` this iteration:
///
/// ```text
/// N'   = N + alpha M
/// R2'  = R2 (N + alpha M) / (N + M)
/// tau' = (tau + Phi) R2' / R2
/// ```
///
/// counted as `steps` iterations of `M / steps` photons each (`steps` 1:
/// the equations as they stand). The ratio R2' / R2 is then the product of
/// the steps' ratios, `N` growing by `alpha M / steps` each, so that an
/// iteration of k times the photons shrinks a radius as k iterations would:
/// with one step an iteration, the ratio depends on M / N alone, and N
/// grows with M, so R2 after i iterations is the same for any photons an
/// iteration (a radius by iterations, not photons: bigger iterations keep
/// larger radii, and more bias, for the same photons; issue 43). The
/// photons were gathered inside R, so `tau + Phi` is the flux inside R,
/// scaled to R2' at once, as the equations do for one step.
///
/// `m = 0` changes nothing (and so never divides by N + M = 0). Each
/// ratio lies in [alpha, 1], so the radius never grows; a reduction that
/// would underflow R2 to zero (after ~1e300) is not applied, so no
/// region's flux is ever scaled away.
pub fn merge(r: Region, phi: [f64; 3], m: f64, alpha: f64, steps: u32) -> Region {
    if m <= 0.0 {
        return r;
    }
    let ratio = if steps <= 1 {
        (r.n + alpha * m) / (r.n + m)
    } else {
        let step = m / steps as f64;
        (0..steps).fold(1.0, |ratio, j| {
            let n = r.n + j as f64 * alpha * step;
            ratio * ((n + alpha * step) / (n + step))
        })
    };
    let r2 = r.r2 * ratio;
    if r2.is_nan() || r2 <= f64::MIN_POSITIVE || !ratio.is_finite() {
        return Region {
            n: r.n + alpha * m,
            r2: r.r2,
            tau: [0, 1, 2].map(|c| r.tau[c] + phi[c]),
        };
    }
    Region {
        n: r.n + alpha * m,
        r2,
        tau: [0, 1, 2].map(|c| (r.tau[c] + phi[c]) * ratio),
    }
}

/// How an iteration's sums become a region's statistics: the radius
/// reduction's alpha and the steps an iteration counts for ([`merge`]),
/// and the visible points each region had (`--eye-rays`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Schedule {
    pub alpha: f64,
    pub steps: u32,
    /// The region's sums add up this many points' deposits: the region's
    /// estimate is their mean (Phi, the bias sum and M each divided by
    /// it), so that N and R follow the photons of one point's disk.
    pub points: u32,
}

/// One region's merge of an iteration from its sums (phi, bias, m) in
/// units: its error statistics, at the radius it was traced with, then the
/// radius reduction ([`merge`]). This iteration's direct light is used up.
#[inline]
fn merge_region(
    region: &mut Region,
    err: &mut error::ErrorStats,
    ld_iter: &mut [f64; 3],
    (phi, bias, m): ([i128; 3], [i128; 3], u64),
    (unit, photons, schedule): (FluxUnit, u64, Schedule),
) {
    // The mean of the region's points (x / 1.0 is x, bit for bit).
    let points = schedule.points as f64;
    // Spelled out: `[T; 3]::map` was a call of its own here (6% of the
    // merge).
    let value = |q: [i128; 3]| {
        [
            unit.value(q[0]) / points,
            unit.value(q[1]) / points,
            unit.value(q[2]) / points,
        ]
    };
    let (phi, bias) = (value(phi), value(bias));
    // This iteration's own estimate of the region, at the radius it was
    // traced with, for the error estimate.
    let area = std::f64::consts::PI * region.r2;
    err.add_iteration(*ld_iter, phi, bias, area, photons);
    *ld_iter = [0.0; 3];
    let m = m as f64 / points;
    *region = merge(*region, phi, m, schedule.alpha, schedule.steps);
}

/// Every region of the image, the direct light, and the global counts.
#[derive(Clone, Debug, PartialEq)]
pub struct Regions {
    /// The grid of regions: the image's size times `strata`.
    pub width: u32,
    pub height: u32,
    /// Regions a pixel along each side (PPM's strata; 1: a region a pixel).
    pub strata: u32,
    pub alpha: f64,
    /// Steps of the radius reduction an iteration counts for ([`merge`]).
    pub radius_steps: u32,
    /// Visible points a region has an iteration ([`Schedule::points`]).
    pub points: u32,
    pub regions: Vec<Region>,
    /// Sum of the per-iteration direct light (RGB).
    pub ld: Vec<[f64; 3]>,
    /// Iterations merged.
    pub iterations: u64,
    /// Photons emitted in all merged iterations (N_e).
    pub photons: u64,
    /// Per region, what the error estimate needs (see `error`).
    pub err: Vec<error::ErrorStats>,
    /// This iteration's direct light, for the error estimate.
    ld_iter: Vec<[f64; 3]>,
    /// `--photon-sampler auto`: what iteration 0's probe counted, and so
    /// which photons iterations 1 on trace; `None` before it, or without
    /// `auto`.
    pub probe: Option<sampler::Probe>,
}

impl Regions {
    pub fn new(width: u32, height: u32, initial_radius: f64, alpha: f64) -> Regions {
        let n = width as usize * height as usize;
        Regions {
            width,
            height,
            strata: 1,
            alpha,
            radius_steps: 1,
            points: 1,
            regions: vec![
                Region {
                    n: 0.0,
                    r2: initial_radius * initial_radius,
                    tau: [0.0; 3],
                };
                n
            ],
            ld: vec![[0.0; 3]; n],
            iterations: 0,
            photons: 0,
            // Some 50 MB at 512 x 512: its pages faulted in on every core.
            err: (0..n).into_par_iter().map(|_| Default::default()).collect(),
            ld_iter: vec![[0.0; 3]; n],
            probe: None,
        }
    }

    /// The same statistics, `strata` x `strata` regions a pixel (the grid's
    /// sides must be multiples of it).
    pub fn with_strata(mut self, strata: u32) -> Regions {
        debug_assert!(
            strata >= 1 && self.width.is_multiple_of(strata) && self.height.is_multiple_of(strata)
        );
        self.strata = strata.max(1);
        self
    }

    /// The same statistics, each iteration counted as `steps` steps of the
    /// radius reduction ([`merge`]), of `points` visible points a region
    /// (`--eye-rays`).
    pub fn with_schedule(mut self, steps: u32, points: u32) -> Regions {
        self.radius_steps = steps.clamp(1, MAX_RADIUS_STEPS);
        self.points = points.max(1);
        self
    }

    fn schedule(&self) -> Schedule {
        Schedule {
            alpha: self.alpha,
            steps: self.radius_steps,
            points: self.points,
        }
    }

    /// Statistics read back from a checkpoint.
    pub fn restore(
        width: u32,
        height: u32,
        alpha: f64,
        regions: Vec<(f64, f64, [f64; 3])>,
        ld: Vec<[f64; 3]>,
        iterations: u64,
        photons: u64,
    ) -> Regions {
        let mut r = Regions::new(width, height, 1.0, alpha);
        r.regions = regions
            .into_iter()
            .map(|(n, r2, tau)| Region { n, r2, tau })
            .collect();
        r.ld = ld;
        r.iterations = iterations;
        r.photons = photons;
        r
    }

    /// The current radius of every region, as the workers receive it.
    pub fn radii_f32(&self) -> Vec<f32> {
        self.regions
            .par_iter()
            .map(|r| r.r2.sqrt() as f32)
            .collect()
    }

    /// The radii the footprints chose for rows starting at `first_row`
    /// (a worker's answer; empty: none): each region without one yet
    /// (R2 = 0) takes its radius, if it is not 0 (no visible point).
    pub fn choose_radii(&mut self, first_row: u32, radii: &[f32]) {
        let start = first_row as usize * self.width as usize;
        for (r, &chosen) in self.regions[start..start + radii.len()]
            .iter_mut()
            .zip(radii)
        {
            if r.r2 == 0.0 && chosen > 0.0 {
                r.r2 = chosen as f64 * chosen as f64;
            }
        }
    }

    /// Of the regions with a radius: how many, their median radius, and
    /// how many are at `largest` (what to tell a user of the radii chosen).
    pub fn radii_chosen(&self, largest: f64) -> (usize, f64, usize) {
        let mut r: Vec<f64> = self
            .regions
            .iter()
            .filter(|r| r.r2 > 0.0)
            .map(|r| r.r2)
            .collect();
        let at_max = r
            .iter()
            .filter(|&&r2| r2 >= largest * largest * (1.0 - 1e-6))
            .count();
        let median = match r.len() {
            0 => 0.0,
            n => *r.select_nth_unstable_by(n / 2, f64::total_cmp).1,
        };
        (r.len(), median.sqrt(), at_max)
    }

    /// Adds one iteration's direct light for rows starting at `first_row`.
    pub fn add_ld(&mut self, first_row: u32, rgb: &[f32]) {
        let start = first_row as usize * self.width as usize;
        let end = start + rgb.len() / 3;
        self.ld[start..end]
            .par_iter_mut()
            .zip(&mut self.ld_iter[start..end])
            .zip(rgb.par_chunks_exact(3))
            .for_each(|((l, it), px)| {
                for c in 0..3 {
                    l[c] += px[c] as f64;
                    it[c] = px[c] as f64;
                }
            });
    }

    /// Merges one iteration from its photon sums (in units of `unit`,
    /// converted to f64 once, so the same bits whatever their grouping):
    /// the error statistics, then the radius reduction of every region
    /// that received photons.
    pub fn merge_iteration(&mut self, sums: &IterationSums, unit: FluxUnit, photons: u64) {
        let schedule = self.schedule();
        // Every region on its own, so on the rayon pool.
        self.regions
            .par_iter_mut()
            .zip(&mut self.err)
            .zip(&mut self.ld_iter)
            .enumerate()
            .for_each(|(j, ((region, err), ld_iter))| {
                let sums = (sums.phi[j], sums.bias[j], sums.m[j]);
                merge_region(region, err, ld_iter, sums, (unit, photons, schedule));
            });
        self.photons += photons;
        self.iterations += 1;
    }

    /// [`partial::sum_partials`] of `signed` and [`Regions::merge_iteration`]
    /// of the sums, the same bits, in one pass: each stripe of regions is
    /// summed into a buffer small enough to stay in cache and merged from
    /// it at once, where the two apart write 27 MB of sums at 512 x 512 and
    /// read them back from memory.
    pub fn merge_partials(&mut self, signed: &[partial::Signed<'_>], unit: FluxUnit, photons: u64) {
        // 2,048 regions: 208 kB of sums, half a core's L2 on the machine
        // of benches/HISTORY.md.
        const STRIPE: usize = 2048;
        let schedule = self.schedule();
        self.regions
            .par_chunks_mut(STRIPE)
            .zip(self.err.par_chunks_mut(STRIPE))
            .zip(self.ld_iter.par_chunks_mut(STRIPE))
            .enumerate()
            .for_each_init(
                IterationSums::default,
                |s, (k, ((region, err), ld_iter))| {
                    let n = region.len();
                    s.phi.resize(n, [0; 3]);
                    s.bias.resize(n, [0; 3]);
                    s.m.resize(n, 0);
                    let lo = (k * STRIPE) as u32;
                    partial::sum_stripe(lo, signed, &mut s.phi, &mut s.bias, &mut s.m);
                    for j in 0..n {
                        let sums = (s.phi[j], s.bias[j], s.m[j]);
                        merge_region(
                            &mut region[j],
                            &mut err[j],
                            &mut ld_iter[j],
                            sums,
                            (unit, photons, schedule),
                        );
                    }
                },
            );
        self.photons += photons;
        self.iterations += 1;
    }

    /// The image: each pixel the mean of its regions' radiance
    /// ([`Regions::region_image`]).
    pub fn image(&self) -> Image {
        self.region_image().mean_of_blocks(self.strata)
    }

    /// Radiance L = Ld / iterations + tau / (N_e pi R2) of every region
    /// (docs/design.md, step 5).
    pub fn region_image(&self) -> Image {
        let mut img = Image::new(self.width, self.height);
        let ld_scale = if self.iterations > 0 {
            1.0 / self.iterations as f64
        } else {
            0.0
        };
        img.rgb
            .par_chunks_mut(3)
            .zip(&self.regions)
            .zip(&self.ld)
            .for_each(|((px, r), ld)| {
                let denom = self.photons as f64 * std::f64::consts::PI * r.r2;
                for c in 0..3 {
                    let indirect = if denom > 0.0 { r.tau[c] / denom } else { 0.0 };
                    px[c] = (ld[c] * ld_scale + indirect) as f32;
                }
            });
        img
    }
}

#[cfg(test)]
mod tests;
