//! The settings' wire form: their checks on the way in ([`TryFrom`] of
//! `pb::IterationSettings`, refusing by name with [`SettingsError`]), the
//! one conversion on the way out, the checkpoint's bytes, and the
//! differences a resume names by flag.

use super::*;

/// Why settings were refused: by a worker, as `INVALID_ARGUMENT`.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SettingsError {
    #[error("the iteration's settings are missing")]
    Missing,
    #[error("the iteration's settings do not decode: {0}")]
    Decode(String),
    #[error(
        "image size {0}x{1} is not within 1..={MAX_SIDE} a side and {MAX_PIXELS} (2^25) pixels"
    )]
    Size(u32, u32),
    #[error("lens: aperture_radius {0:?} must be >= 0 and focus_distance {1:?} > 0, both finite")]
    Lens(Option<f32>, Option<f32>),
    #[error("shutter ({0:?}, {1:?}) must give both times, finite, open <= close")]
    Shutter(Option<f64>, Option<f64>),
    #[error("kernel {0} is unknown")]
    Kernel(i32),
    #[error("photon sampler {0} is unknown")]
    PhotonSampler(i32),
    #[error("camera sampler {0} is unknown")]
    CameraSampler(i32),
    #[error("specular paths {0} is not within 0..={MAX_SPECULAR_PATHS}")]
    SpecularPaths(u32),
    #[error("edge paths {0} is not within 0..={MAX_SPECULAR_PATHS}")]
    EdgePaths(u32),
    #[error("eye rays {0} is not within 0..={MAX_EYE_RAYS}")]
    EyeRays(u32),
    #[error("eye points {0} is not within 0..=eye rays ({1})")]
    EyePoints(u32, u32),
    #[error("photon chains of length {0} (1..={MAX_CHAIN_LENGTH}) for {1} photons (at least 1)")]
    PhotonChains(u32, u64),
    #[error("footprint radius scale {0} and largest radius {1} must both be finite and positive")]
    Footprint(f32, f32),
    #[error("flux exponent {0} is not within {lo}..={hi}", lo = FLUX_EXPONENTS.start(), hi = FLUX_EXPONENTS.end())]
    FluxExponent(i32),
}

/// An image or grid of `w` x `h`: each side within 1..=[`MAX_SIDE`], and
/// at most [`MAX_PIXELS`] in all.
pub fn check_size(w: u32, h: u32) -> Result<(), SettingsError> {
    let sides = (1..=MAX_SIDE).contains(&w) && (1..=MAX_SIDE).contains(&h);
    if !sides || w as u64 * h as u64 > MAX_PIXELS {
        return Err(SettingsError::Size(w, h));
    }
    Ok(())
}

fn sequence(v: i32, err: fn(i32) -> SettingsError) -> Result<Sequence, SettingsError> {
    match pb::PhotonSampler::try_from(v) {
        Ok(pb::PhotonSampler::Independent) => Ok(Sequence::Independent),
        Ok(pb::PhotonSampler::Sobol) => Ok(Sequence::Sobol),
        Err(_) => Err(err(v)),
    }
}

fn sequence_pb(s: Sequence) -> i32 {
    match s {
        Sequence::Independent => pb::PhotonSampler::Independent as i32,
        Sequence::Sobol => pb::PhotonSampler::Sobol as i32,
    }
}

impl TryFrom<&pb::IterationSettings> for IterationSettings {
    type Error = SettingsError;

    fn try_from(m: &pb::IterationSettings) -> Result<Self, SettingsError> {
        check_size(m.width, m.height)?;
        let shutter = match (m.shutter_open, m.shutter_close) {
            (None, None) => None,
            (Some(a), Some(b)) if a.is_finite() && b.is_finite() && a <= b => Some((a, b)),
            (a, b) => return Err(SettingsError::Shutter(a, b)),
        };
        let footprint = match &m.footprint_radius {
            None => None,
            Some(f) if [f.scale, f.max].iter().all(|v| v.is_finite() && *v > 0.0) => {
                Some(FootprintRadius {
                    scale: f.scale,
                    max: f.max,
                })
            }
            Some(f) => return Err(SettingsError::Footprint(f.scale, f.max)),
        };
        if !FLUX_EXPONENTS.contains(&m.flux_exponent) {
            return Err(SettingsError::FluxExponent(m.flux_exponent));
        }
        let eye_rays = match m.eye_rays {
            // Unset: one path.
            0 => 1,
            n @ 1..=MAX_EYE_RAYS => n,
            n => return Err(SettingsError::EyeRays(n)),
        };
        Ok(IterationSettings {
            width: m.width,
            height: m.height,
            seed: m.seed,
            max_depth: m.max_depth,
            max_photon_depth: m.max_photon_depth,
            lens: Lens::checked(m.aperture_radius, m.focus_distance)?,
            shutter,
            kernel: match pb::Kernel::try_from(m.kernel) {
                Ok(pb::Kernel::Smooth) => Kernel::Smooth,
                Ok(pb::Kernel::Disk) => Kernel::Disk,
                Err(_) => return Err(SettingsError::Kernel(m.kernel)),
            },
            photon_sampler: sequence(m.photon_sampler, SettingsError::PhotonSampler)?,
            camera_sampler: sequence(m.camera_sampler, SettingsError::CameraSampler)?,
            specular_paths: match m.specular_paths {
                // Unset (proto3's 0): the path alone.
                0 => 1,
                n @ 1..=MAX_SPECULAR_PATHS => n,
                n => return Err(SettingsError::SpecularPaths(n)),
            },
            edge_paths: match m.edge_paths {
                0 => 1,
                n @ 1..=MAX_SPECULAR_PATHS => n,
                n => return Err(SettingsError::EdgePaths(n)),
            },
            footprint,
            flux: FluxUnit {
                exponent: m.flux_exponent,
            },
            eye_rays,
            eye_points: match m.eye_points {
                // Unset: the first path's point.
                0 => 1,
                n if n <= eye_rays => n,
                n => return Err(SettingsError::EyePoints(n, eye_rays)),
            },
            photon_chains: match &m.photon_chains {
                None => None,
                Some(c) if (1..=MAX_CHAIN_LENGTH).contains(&c.length) && c.photons > 0 => {
                    Some(PhotonChains {
                        length: c.length,
                        photons: c.photons,
                    })
                }
                Some(c) => return Err(SettingsError::PhotonChains(c.length, c.photons)),
            },
        })
    }
}

impl From<&IterationSettings> for pb::IterationSettings {
    fn from(s: &IterationSettings) -> Self {
        pb::IterationSettings {
            width: s.width,
            height: s.height,
            seed: s.seed,
            max_depth: s.max_depth,
            max_photon_depth: s.max_photon_depth,
            aperture_radius: s.lens.aperture_radius,
            focus_distance: s.lens.focus_distance,
            shutter_open: s.shutter.map(|t| t.0),
            shutter_close: s.shutter.map(|t| t.1),
            kernel: match s.kernel {
                Kernel::Smooth => pb::Kernel::Smooth as i32,
                Kernel::Disk => pb::Kernel::Disk as i32,
            },
            photon_sampler: sequence_pb(s.photon_sampler),
            camera_sampler: sequence_pb(s.camera_sampler),
            specular_paths: s.specular_paths,
            edge_paths: s.edge_paths,
            footprint_radius: s.footprint.map(|f| pb::FootprintRadius {
                scale: f.scale,
                max: f.max,
            }),
            flux_exponent: s.flux.exponent,
            eye_rays: s.eye_rays,
            eye_points: s.eye_points,
            photon_chains: s.photon_chains.map(|c| pb::PhotonChains {
                length: c.length,
                photons: c.photons,
            }),
        }
    }
}

impl IterationSettings {
    /// The settings' bytes: the protobuf encoding of their message, whose
    /// fields prost writes in a fixed order, so equal settings are equal
    /// bytes (a checkpoint's identity holds them).
    pub fn to_bytes(&self) -> Vec<u8> {
        prost::Message::encode_to_vec(&pb::IterationSettings::from(self))
    }

    /// The settings of [`Self::to_bytes`], checked.
    pub fn from_bytes(b: &[u8]) -> Result<IterationSettings, SettingsError> {
        let m = <pb::IterationSettings as prost::Message>::decode(b)
            .map_err(|e| SettingsError::Decode(e.to_string()))?;
        IterationSettings::try_from(&m)
    }

    /// What differs between `self` (a checkpoint's) and `now`, each named
    /// by the flag that sets it.
    pub fn differences(&self, now: &IterationSettings) -> Vec<String> {
        let mut d = Vec::new();
        macro_rules! field {
            ($($f:ident).+, $name:expr) => {
                if self.$($f).+ != now.$($f).+ {
                    d.push(format!(
                        "{} ({:?} in the checkpoint, {:?} now)",
                        $name, self.$($f).+, now.$($f).+
                    ));
                }
            };
        }
        field!(width, "--width (regions a row)");
        field!(height, "--height (regions a column)");
        field!(seed, "--seed");
        field!(max_depth, "--max-depth");
        field!(max_photon_depth, "--max-photon-depth");
        field!(lens.aperture_radius, "--aperture");
        field!(lens.focus_distance, "--focus-distance");
        field!(shutter, "--shutter");
        field!(kernel, "--kernel");
        field!(photon_sampler, "--photon-sampler");
        field!(camera_sampler, "--camera-sampler");
        field!(specular_paths, "--specular-paths");
        field!(edge_paths, "--edge-paths");
        field!(footprint, "--initial-radius or --radius-footprints");
        field!(flux, "the lights' power (the flux unit)");
        field!(eye_rays, "--eye-rays");
        field!(eye_points, "--eye-points");
        field!(
            photon_chains,
            "--photon-sampler adaptive or --chain-photons"
        );
        d
    }
}
