//! The SPPM/PPM requests a worker takes, checked (`TryFrom`, beside their
//! RPCs): `BeginIteration` as an [`IterationJob`], `TracePhotons` as a
//! photon range.
//!
//! Step 2 of an SPPM/PPM iteration: the worker checks the request (docs/design.md, "The iteration, step by step").

use super::convert::{RequestError, scene_hash};
use sppm_proto::iteration::{IterationSettings, SettingsError};
use sppm_proto::{codec, pb};

/// Largest photon batch accepted.
pub const MAX_BATCH: u32 = 1 << 24;

/// A checked `BeginIteration`.
#[derive(Clone, Debug)]
pub struct IterationJob {
    pub scene_hash: [u8; 32],
    /// The render's settings, the same every iteration.
    pub settings: IterationSettings,
    pub iteration: u64,
    pub camera_iteration: u64,
    pub radii: Vec<f32>,
    pub ld_rows: std::ops::Range<u32>,
    /// Trace the next iteration's camera pass ahead, with this camera
    /// iteration, once this one's photons are taken.
    pub ahead: Option<u64>,
    /// Photons `[first, first + count)` to trace once the grid is ready.
    pub first_batch: Option<(u64, u32)>,
    /// The render it belongs to (0: not said).
    pub render: u64,
    /// The camera pass is divided: this worker traces the visible points
    /// of `ld_rows` only, and waits for the others' (`ShareVisiblePoints`).
    pub divided: bool,
    /// The pass traced ahead is divided.
    pub ahead_divided: bool,
}

/// Why an SPPM request was refused; becomes `INVALID_ARGUMENT`.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SppmRequestError {
    #[error(transparent)]
    Request(#[from] RequestError),
    #[error(transparent)]
    Settings(#[from] SettingsError),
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
    #[error("a divided camera pass takes its first batch with the visible points shared, not here")]
    FirstBatchDivided,
    #[error(
        "camera iteration {0} to trace ahead is later than the iteration after {1}, or there is none"
    )]
    AheadCameraIteration(u64, u64),
}

impl TryFrom<&pb::IterationRequest> for IterationJob {
    type Error = SppmRequestError;

    fn try_from(r: &pb::IterationRequest) -> Result<Self, Self::Error> {
        let scene_hash = scene_hash(&r.scene_hash)?;
        let settings = r.settings.as_ref().ok_or(SettingsError::Missing)?;
        let settings = IterationSettings::try_from(settings)?;
        let (w, h) = (settings.width, settings.height);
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
        let first_batch = r
            .first_batch
            .as_ref()
            .map(|b| photon_range(b.first, b.count))
            .transpose()?;
        if r.divided && first_batch.is_some() {
            return Err(SppmRequestError::FirstBatchDivided);
        }
        Ok(IterationJob {
            scene_hash,
            settings,
            iteration: r.iteration,
            camera_iteration: r.camera_iteration,
            radii,
            ld_rows: r.ld_first_row..r.ld_first_row + r.ld_rows,
            ahead: r.ahead_camera_iteration,
            first_batch,
            render: r.render,
            divided: r.divided,
            ahead_divided: r.ahead_divided,
        })
    }
}

impl IterationJob {
    /// The next iteration's job as traced ahead: this one's, with its
    /// camera iteration and no radii (they are not known yet).
    pub(super) fn next(&self) -> Option<IterationJob> {
        Some(IterationJob {
            iteration: self.iteration.checked_add(1)?,
            camera_iteration: self.ahead?,
            radii: Vec::new(),
            ahead: None,
            first_batch: None,
            divided: self.ahead_divided,
            ..self.clone()
        })
    }

    /// What the camera pass depends on: all but the radii and whether a
    /// pass is traced ahead (the flux unit and the footprint rule are in
    /// the settings, and so in the key, though the pass reads neither).
    /// The photon chains are not: `--photon-sampler auto` turns them on
    /// from iteration 1, whose pass was traced ahead without them.
    pub(super) fn camera_key(&self) -> CameraKey {
        CameraKey {
            scene_hash: self.scene_hash,
            settings: IterationSettings {
                photon_chains: None,
                ..self.settings
            },
            iteration: self.iteration,
            camera_iteration: self.camera_iteration,
            ld_rows: self.ld_rows.clone(),
            divided: self.divided,
        }
    }

    /// The rows whose visible points this worker traces.
    pub(super) fn point_rows(&self) -> std::ops::Range<u32> {
        if self.divided {
            self.ld_rows.clone()
        } else {
            0..self.settings.height
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub(super) struct CameraKey {
    scene_hash: [u8; 32],
    settings: IterationSettings,
    iteration: u64,
    camera_iteration: u64,
    ld_rows: std::ops::Range<u32>,
    divided: bool,
}

/// A checked `ShareVisiblePoints` (the points themselves are checked as
/// they are decoded, `service::points`).
#[derive(Clone, Debug)]
pub struct SharedJob {
    pub scene_hash: [u8; 32],
    pub iteration: u64,
    pub render: u64,
    /// (first row, rows, points) of each share sent.
    pub rows: Vec<(u32, u32, bytes::Bytes)>,
    pub first_batch: Option<(u64, u32)>,
}

impl TryFrom<&pb::SharedPoints> for SharedJob {
    type Error = SppmRequestError;

    fn try_from(r: &pb::SharedPoints) -> Result<Self, Self::Error> {
        let first_batch = r
            .first_batch
            .as_ref()
            .map(|b| photon_range(b.first, b.count))
            .transpose()?;
        Ok(SharedJob {
            scene_hash: scene_hash(&r.scene_hash)?,
            iteration: r.iteration,
            render: r.render,
            rows: r
                .rows
                .iter()
                .map(|p| (p.first_row, p.rows, p.points.clone()))
                .collect(),
            first_batch,
        })
    }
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
