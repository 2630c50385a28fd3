//! The SPPM/PPM iteration's contract, declared once: what the coordinator
//! and its workers must agree on for an iteration to be traced and merged
//! (docs/design.md, "One SPPM iteration"). Both sides use these types as
//! they are, the worker's light transport included; nothing here touches
//! the network.
//!
//! - [`IterationSettings`]: everything the camera and photon passes are
//!   traced with, the same for every iteration of a render, checked on
//!   the way in ([`TryFrom`] of its message) and written in one
//!   conversion on the way out; the checkpoint's identity is its bytes.
//! - [`FluxUnit`]: the fixed-point unit 2^e of the photon sums.
//! - [`RegionSums`]: a partial's per-region sums of Hachisuka–Jensen's
//!   photon statistics (Phi, M, and the bias sum), as a worker returns
//!   them and the coordinator decodes them (`codec` holds their bytes).
//! - [`FootprintRadius`]: how a region's initial radius R follows its
//!   pixel's footprint.
//!
//! A setting that reaches the photon loop is a field of
//! [`IterationSettings`] and of its message `pb::IterationSettings`, both
//! conversions (`wire`), and a label in [`IterationSettings::differences`]:
//! this file, `iteration/wire.rs`, the `.proto` and the command line.
//!
//! Step 0 of an SPPM/PPM iteration: the settings every step is traced with (docs/design.md, "The iteration, step by step").

use crate::pb;

/// The most pixels an image has, and the most regions a grid has.
pub use crate::MAX_PIXELS;
/// The most regions along a side of the grid, and pixels along a side of
/// an image.
pub use crate::MAX_SIDE;

/// The most camera rays [`IterationSettings::specular_paths`] may ask for:
/// the further rays' streams are indexed by `region * 256 + ray`.
pub const MAX_SPECULAR_PATHS: u32 = 1 << 8;

/// The most camera paths [`IterationSettings::eye_rays`] may ask for: a
/// region's further paths' streams are indexed by `region * 256 + path`.
pub const MAX_EYE_RAYS: u32 = 1 << 8;

/// The longest photon chain [`PhotonChains::length`] may ask for: a chain
/// is traced whole on one thread, so its length is the grain of the
/// photon pass's parallel work.
pub const MAX_CHAIN_LENGTH: u32 = 1 << 20;

/// The photons of an iteration as Markov chains (`--photon-sampler
/// adaptive`): photon k is step k mod `length` of chain k / `length`, and
/// the last chain ends at photon `photons`, the iteration's count.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PhotonChains {
    /// Steps a chain (1..=[`MAX_CHAIN_LENGTH`]).
    pub length: u32,
    /// Photons the iteration traces (> 0).
    pub photons: u64,
}

impl PhotonChains {
    /// Chain `c`'s photons, [first, end), within the iteration's.
    pub fn steps(&self, c: u64) -> (u64, u64) {
        let first = c.saturating_mul(self.length as u64);
        (
            first.min(self.photons),
            first.saturating_add(self.length as u64).min(self.photons),
        )
    }
}

/// Exponents a request may carry: 2^e and 2^-e are normal f64 far inside
/// their range.
pub const FLUX_EXPONENTS: std::ops::RangeInclusive<i32> = -300..=300;

/// Fraction bits below one photon's flux: with the unit at 2^-32 of the
/// lights' power, a region's i64 holds some 2^31 photons of full power per
/// partial (the smooth kernel weighs a photon at most 3.5) before it would
/// overflow, which is detected, never wrapped.
pub const FLUX_FRACTION_BITS: i32 = 32;

/// The settings of every iteration of one SPPM or PPM render, as the
/// worker traces them. Built by the coordinator from its command line,
/// sent in every `BeginIteration`, checked by the worker with
/// `IterationSettings::try_from(&pb::IterationSettings)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IterationSettings {
    /// The regions' grid: the image's size times PPM's strata along a side.
    pub width: u32,
    pub height: u32,
    /// The render's seed: every random number is a function of (seed,
    /// iteration, purpose, index).
    pub seed: u64,
    /// Surfaces a camera path reaches, at most (0: unbounded).
    pub max_depth: u32,
    /// Surfaces a photon path reaches, at most (0: unbounded; Russian
    /// roulette ends it). The first hit is direct light's, so a photon
    /// deposits at the diffuse ones among its next `max_photon_depth - 1`
    /// (`--max-photon-depth`; by default `--max-depth`'s value).
    pub max_photon_depth: u32,
    /// Command-line overrides of the scene camera's lens.
    pub lens: Lens,
    /// Animation-time interval of the shutter (motion blur); `None`: 0.
    pub shutter: Option<(f64, f64)>,
    /// The density-estimation kernel.
    pub kernel: Kernel,
    /// Where the photons' random numbers come from.
    pub photon_sampler: Sequence,
    /// Where each region's camera sample and first light sample come from
    /// (`Sobol`: its own scrambled sequence over the iterations).
    pub camera_sampler: Sequence,
    /// Camera paths whose delta-chain emission a region averages each
    /// iteration if its centre sees a mirror or glass first (1: the
    /// visible point's path alone); at most [`MAX_SPECULAR_PATHS`].
    pub specular_paths: u32,
    /// Camera paths whose delta-chain emission a region averages if the
    /// chains of a 3 x 3 grid of rays over it differ (a light's edge seen
    /// straight or along mirrors and glass); the larger of this and
    /// `specular_paths`; at most [`MAX_SPECULAR_PATHS`].
    pub edge_paths: u32,
    /// How a region whose radius is 0 (not chosen yet) chooses one;
    /// `None`: every radius is as the coordinator sends it.
    pub footprint: Option<FootprintRadius>,
    /// The fixed-point unit of the iteration's photon sums.
    pub flux: FluxUnit,
    /// Camera paths a region traces each iteration (1: one); at most
    /// [`MAX_EYE_RAYS`]. The region's Ld is their mean: a big iteration
    /// gets the direct light's eye rays (edges, depth of field, what is
    /// seen through glass) as many small ones would have.
    pub eye_rays: u32,
    /// Of those, the first this many leave a visible point each in the
    /// region (1..=`eye_rays`); the coordinator divides the region's sums
    /// by their number. Each point costs every photon near it a deposit.
    pub eye_points: u32,
    /// `Some`: the photons are Markov chains whose target is their
    /// path's visibility, `photon_sampler` their uniform samples' sequence
    /// (docs/design.md, "Adaptive photons"); `None`: each photon on its own.
    pub photon_chains: Option<PhotonChains>,
}

impl Default for IterationSettings {
    /// 512 x 512, seed 0, unbounded paths, the scene's lens, the smooth
    /// kernel, independent samples, one specular path, radii as sent, and
    /// the unit of lights of power 1.
    fn default() -> Self {
        IterationSettings {
            width: 512,
            height: 512,
            seed: 0,
            max_depth: 0,
            max_photon_depth: 0,
            lens: Lens::default(),
            shutter: None,
            kernel: Kernel::Smooth,
            photon_sampler: Sequence::Independent,
            camera_sampler: Sequence::Independent,
            specular_paths: 1,
            edge_paths: 1,
            footprint: None,
            flux: FluxUnit::for_power(1.0),
            eye_rays: 1,
            eye_points: 1,
            photon_chains: None,
        }
    }
}

/// Command-line overrides of the camera's lens (metres).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Lens {
    pub aperture_radius: Option<f32>,
    pub focus_distance: Option<f32>,
}

impl Lens {
    /// The overrides, checked: an aperture finite and >= 0, a focus
    /// distance finite and > 0.
    pub fn checked(
        aperture_radius: Option<f32>,
        focus_distance: Option<f32>,
    ) -> Result<Lens, SettingsError> {
        let ok_a = aperture_radius.is_none_or(|a| a.is_finite() && a >= 0.0);
        let ok_f = focus_distance.is_none_or(|f| f.is_finite() && f > 0.0);
        if !(ok_a && ok_f) {
            return Err(SettingsError::Lens(aperture_radius, focus_distance));
        }
        Ok(Lens {
            aperture_radius,
            focus_distance,
        })
    }
}

/// The density-estimation kernel of the photon pass (its weights are the
/// worker's `integrators::sppm::kernel`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Kernel {
    /// 7/(2 pi R^2) (1 - 10 t^3 + 15 t^4 - 6 t^5): smooth, so its
    /// Laplacian estimates the bias (Hachisuka, Jarosz & Jensen 2010).
    #[default]
    Smooth,
    /// 1/(pi R^2) on the disk (Hachisuka & Jensen 2009): no bias estimate.
    Disk,
}

/// The sequence a path draws its random numbers from (the worker's
/// `sampling::qmc`; `PhotonSampler` on the wire).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Sequence {
    /// Its own hash stream, independent of every other path's.
    #[default]
    Independent,
    /// Its first dimensions from an Owen-scrambled Sobol sequence.
    Sobol,
}

/// The initial radius of a region from its visible point's footprint
/// (docs/design.md, "Who holds the radius"): `scale` times the radius of
/// the disk whose area is the pixel's footprint at the visible point
/// (camera ray differentials, Igehy 1999), within [max / 1024, max];
/// `max` where the footprint is not known.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FootprintRadius {
    pub scale: f32,
    pub max: f32,
}

impl FootprintRadius {
    /// The radius of a visible point of footprint `footprint` (0: unknown).
    #[inline]
    pub fn radius(&self, footprint: f32) -> f32 {
        let r = self.scale * footprint;
        if r > 0.0 && r.is_finite() {
            r.clamp(self.max / 1024.0, self.max)
        } else {
            self.max
        }
    }
}

/// The fixed-point unit of the photon pass's sums: a deposit of flux x
/// counts `round(x / 2^exponent)` as an i64 (the worker's
/// `integrators::sppm::partial`), so sums are exact integers and any
/// grouping of the same photons (batches, threads, workers, relays) gives
/// the same bits. The unit is a power of two, so scaling is exact.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FluxUnit {
    pub exponent: i32,
}

impl FluxUnit {
    /// The unit for lights of total power `light_power`: 2^-32 of the power
    /// rounded up to a power of two (2^-32 if there is no light).
    pub fn for_power(light_power: f64) -> FluxUnit {
        let e = if light_power.is_finite() && light_power > 0.0 {
            light_power.log2().ceil() as i32 - FLUX_FRACTION_BITS
        } else {
            -FLUX_FRACTION_BITS
        };
        FluxUnit {
            exponent: e.clamp(*FLUX_EXPONENTS.start(), *FLUX_EXPONENTS.end()),
        }
    }

    /// A sum of units as a number (rounded to f64 once, the same way
    /// whatever the order of the sum).
    #[inline]
    pub fn value(self, q: i128) -> f64 {
        // i128 -> f64 is a library call (13% of the coordinator's merge),
        // i64 -> f64 one instruction; both round to nearest, so a q that
        // fits an i64 gives the same bits either way.
        let x = match i64::try_from(q) {
            Ok(v) => v as f64,
            Err(_) => wide(q),
        };
        x * self.watts()
    }

    /// 2^exponent: the flux (W) of one unit, exactly (a normal f64 for
    /// every exponent a request may carry), without `powi`'s library call.
    #[inline]
    pub fn watts(self) -> f64 {
        pow2(self.exponent)
    }

    /// 2^-exponent: units per watt, exactly.
    #[inline]
    pub fn per_watt(self) -> f64 {
        pow2(-self.exponent)
    }
}

#[inline]
fn pow2(e: i32) -> f64 {
    match e {
        e @ -1022..=1023 => f64::from_bits(((1023 + e) as u64) << 52),
        e => far_pow2(e),
    }
}

// Out of line, so the compiler cannot turn the branches above into both
// ways computed and one kept (it did: the library calls ran every time).
#[cold]
#[inline(never)]
fn wide(q: i128) -> f64 {
    q as f64
}

#[cold]
#[inline(never)]
fn far_pow2(e: i32) -> f64 {
    f64::powi(2.0, e)
}

/// A partial's per-region sums of one iteration's photons (Hachisuka &
/// Jensen 2009, eq. 5-6: the flux Phi and the photon count M that a
/// region's visible point gathered), sparse: only regions that received a
/// photon, in increasing order, in the iteration's [`FluxUnit`]. The same
/// type from the worker's accumulator to the coordinator's merge;
/// `codec::partial` holds its bytes on the wire.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RegionSums {
    /// Region (pixel) indices, strictly increasing.
    pub regions: Vec<u32>,
    /// Kernel-weighted flux Phi per region in units (RGB, >= 0).
    pub phi: Vec<[i64; 3]>,
    /// Photons M per region (> 0).
    pub m: Vec<u32>,
    /// Bias-weighted flux per region in units (RGB, any sign): the
    /// kernel's Laplacian times 5/96 R^2, zero with the disk kernel.
    pub bias: Vec<[i64; 3]>,
}

mod wire;
pub use wire::{SettingsError, check_size};

#[cfg(test)]
mod tests;
