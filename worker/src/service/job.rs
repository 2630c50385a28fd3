//! The SPPM/PPM requests a worker takes, checked (`TryFrom`, beside their
//! RPCs): `BeginIteration` as an [`IterationJob`], `TracePhotons` as a
//! photon range.

use super::convert::{RequestError, image_size, lens, scene_hash};
use crate::integrators::sppm::{FixedPoint, FootprintRadius, PhotonSampler, SppmSettings};
use sppm_proto::{codec, pb};

/// Largest photon batch accepted.
pub const MAX_BATCH: u32 = 1 << 24;

/// A checked `BeginIteration`.
#[derive(Clone, Debug)]
pub struct IterationJob {
    pub scene_hash: [u8; 32],
    pub settings: crate::integrators::sppm::SppmSettings,
    pub iteration: u64,
    pub camera_iteration: u64,
    pub radii: Vec<f32>,
    pub ld_rows: std::ops::Range<u32>,
    /// Animation-time interval of the shutter.
    pub shutter: Option<(f64, f64)>,
    /// The fixed-point unit of the iteration's sums.
    pub unit: FixedPoint,
    /// Trace the next iteration's camera pass ahead, with this camera
    /// iteration, once this one's photons are taken.
    pub ahead: Option<u64>,
    /// Photons `[first, first + count)` to trace once the grid is ready.
    pub first_batch: Option<(u64, u32)>,
    /// The render it belongs to (0: not said).
    pub render: u64,
    /// How a region whose radius is 0 chooses one.
    pub footprint: Option<FootprintRadius>,
}

/// Why an SPPM request was refused; becomes `INVALID_ARGUMENT`.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SppmRequestError {
    #[error(transparent)]
    Request(#[from] RequestError),
    #[error(transparent)]
    Radii(#[from] sppm_proto::codec::CodecError),
    #[error("direct-light rows [{0}, {0} + {1}) are outside the image's {2} rows")]
    Rows(u32, u32, u32),
    #[error("photon count {0} is not within 1..={MAX_BATCH}")]
    Count(u32),
    #[error("photons [{0}, {0} + {1}) run past the last photon index")]
    PhotonRange(u64, u32),
    #[error("camera iteration {0} is later than iteration {1}")]
    CameraIteration(u64, u64),
    #[error(
        "camera iteration {0} to trace ahead is later than the iteration after {1}, or there is none"
    )]
    AheadCameraIteration(u64, u64),
    #[error("shutter ({0:?}, {1:?}) must give both times, finite, open <= close")]
    Shutter(Option<f64>, Option<f64>),
    #[error("kernel {0} is unknown")]
    Kernel(i32),
    #[error("photon sampler {0} is unknown")]
    Sampler(i32),
    #[error("camera sampler {0} is unknown")]
    CameraSampler(i32),
    #[error("specular paths {0} is not within 0..={max}", max = crate::integrators::sppm::MAX_SPECULAR_PATHS)]
    SpecularPaths(u32),
    #[error("footprint radius scale {0} and largest radius {1} must both be finite and positive")]
    Footprint(f32, f32),
    #[error("flux exponent {0} is not within {lo}..={hi}", lo = codec::FLUX_EXPONENTS.start(), hi = codec::FLUX_EXPONENTS.end())]
    FluxExponent(i32),
}

impl TryFrom<&pb::IterationRequest> for IterationJob {
    type Error = SppmRequestError;

    fn try_from(r: &pb::IterationRequest) -> Result<Self, Self::Error> {
        IterationJob::parse(r)
    }
}

impl IterationJob {
    fn parse(r: &pb::IterationRequest) -> Result<Self, SppmRequestError> {
        let scene_hash = scene_hash(&r.scene_hash)?;
        let (w, h) = (r.width, r.height);
        image_size(w, h)?;
        let radii = codec::unpack_non_negative_zstd(&r.radii, "radii", w as usize * h as usize)?;
        if let Some(c) = r.ahead_camera_iteration
            && r.iteration.checked_add(1).is_none_or(|next| c > next)
        {
            return Err(SppmRequestError::AheadCameraIteration(c, r.iteration));
        }
        if r.ld_first_row
            .checked_add(r.ld_rows)
            .is_none_or(|end| end > h)
        {
            return Err(SppmRequestError::Rows(r.ld_first_row, r.ld_rows, h));
        }
        if r.camera_iteration > r.iteration {
            return Err(SppmRequestError::CameraIteration(
                r.camera_iteration,
                r.iteration,
            ));
        }
        let shutter = match (r.shutter_open, r.shutter_close) {
            (None, None) => None,
            (Some(a), Some(b)) if a.is_finite() && b.is_finite() && a <= b => Some((a, b)),
            (a, b) => return Err(SppmRequestError::Shutter(a, b)),
        };
        if !codec::FLUX_EXPONENTS.contains(&r.flux_exponent) {
            return Err(SppmRequestError::FluxExponent(r.flux_exponent));
        }
        let footprint = match &r.footprint_radius {
            None => None,
            Some(f) if [f.scale, f.max].iter().all(|v| v.is_finite() && *v > 0.0) => {
                Some(FootprintRadius {
                    scale: f.scale,
                    max: f.max,
                })
            }
            Some(f) => return Err(SppmRequestError::Footprint(f.scale, f.max)),
        };
        let first_batch = r
            .first_batch
            .as_ref()
            .map(|b| photon_range(b.first, b.count))
            .transpose()?;
        Ok(IterationJob {
            first_batch,
            unit: FixedPoint {
                exponent: r.flux_exponent,
            },
            shutter,
            scene_hash,
            settings: crate::integrators::sppm::SppmSettings {
                width: w,
                height: h,
                seed: r.seed,
                max_depth: r.max_depth,
                lens: lens(r.aperture_radius, r.focus_distance)?,
                kernel: match pb::Kernel::try_from(r.kernel) {
                    Ok(pb::Kernel::Smooth) => crate::integrators::sppm::Kernel::Smooth,
                    Ok(pb::Kernel::Disk) => crate::integrators::sppm::Kernel::Disk,
                    Err(_) => return Err(SppmRequestError::Kernel(r.kernel)),
                },
                sampler: match pb::PhotonSampler::try_from(r.photon_sampler) {
                    Ok(pb::PhotonSampler::Independent) => PhotonSampler::Independent,
                    Ok(pb::PhotonSampler::Sobol) => PhotonSampler::Sobol,
                    Err(_) => return Err(SppmRequestError::Sampler(r.photon_sampler)),
                },
                camera_sobol: match pb::PhotonSampler::try_from(r.camera_sampler) {
                    Ok(pb::PhotonSampler::Independent) => false,
                    Ok(pb::PhotonSampler::Sobol) => true,
                    Err(_) => return Err(SppmRequestError::CameraSampler(r.camera_sampler)),
                },
                specular_paths: match r.specular_paths {
                    // Unset (proto3's 0): the path alone.
                    0 => 1,
                    n @ 1..=crate::integrators::sppm::MAX_SPECULAR_PATHS => n,
                    n => return Err(SppmRequestError::SpecularPaths(n)),
                },
            },
            iteration: r.iteration,
            camera_iteration: r.camera_iteration,
            ahead: r.ahead_camera_iteration,
            radii,
            ld_rows: r.ld_first_row..r.ld_first_row + r.ld_rows,
            render: r.render,
            footprint,
        })
    }

    /// The next iteration's job as traced ahead: this one's, with its
    /// camera iteration and no radii (they are not known yet).
    pub(super) fn next(&self) -> Option<IterationJob> {
        Some(IterationJob {
            iteration: self.iteration.checked_add(1)?,
            camera_iteration: self.ahead?,
            radii: Vec::new(),
            ahead: None,
            first_batch: None,
            ..self.clone()
        })
    }

    /// What the camera pass depends on: all but the radii, the unit and
    /// whether a pass is traced ahead.
    pub(super) fn camera_key(&self) -> CameraKey {
        CameraKey {
            scene_hash: self.scene_hash,
            settings: self.settings,
            iteration: self.iteration,
            camera_iteration: self.camera_iteration,
            ld_rows: self.ld_rows.clone(),
            shutter: self.shutter,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub(super) struct CameraKey {
    scene_hash: [u8; 32],
    settings: SppmSettings,
    iteration: u64,
    camera_iteration: u64,
    ld_rows: std::ops::Range<u32>,
    shutter: Option<(f64, f64)>,
}

/// A checked `TracePhotons`: scene, iteration, first, count.
pub fn photon_batch(r: &pb::PhotonBatch) -> Result<([u8; 32], u64, u64, u32), SppmRequestError> {
    let hash = scene_hash(&r.scene_hash)?;
    let (first, count) = photon_range(r.first, r.count)?;
    Ok((hash, r.iteration, first, count))
}

/// Photons `[first, first + count)`, checked: at most [`MAX_BATCH`], and
/// not past the last photon index.
fn photon_range(first: u64, count: u32) -> Result<(u64, u32), SppmRequestError> {
    if !(1..=MAX_BATCH).contains(&count) {
        return Err(SppmRequestError::Count(count));
    }
    if first.checked_add(count as u64).is_none() {
        return Err(SppmRequestError::PhotonRange(first, count));
    }
    Ok((first, count))
}
