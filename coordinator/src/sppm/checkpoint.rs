//! Versioned, atomic snapshots of the SPPM statistics (write, fsync,
//! rename), from which a render resumes to the same image, bit for bit, as
//! one never interrupted. bincode 2 is kept to this file, so the format's
//! crate can be swapped without touching the rest.
//!
//! A file is the bincode of a [`Snapshot`] and then the BLAKE3 hash of
//! those bytes, so that a file changed by one bit (a flux edited, a disk
//! error, a copy cut short) is refused, not resumed into another image.
//! A file is read only if it is a regular file no larger than a checkpoint
//! of the largest render, and it is decoded with a limit of that size: a
//! length prefix of 2^58 was a "capacity overflow" panic, or an abort on
//! 44 TB.
//!
//! Step 5 of an SPPM/PPM iteration: the checkpoint (docs/design.md, "The iteration, step by step").

use crate::settings::ProgressiveSettings;
use crate::sppm::Regions;
use sppm_proto::iteration::IterationSettings;
use std::io::Write;
use std::path::Path;

const MAGIC: [u8; 8] = *b"SPPMCKPT";
/// 3: the photon sums became exact integers (the batch size left the
/// identity; a version-2 render would not resume to the same bits).
/// 4: PPM's strata (`--ppm-samples`) joined the identity, and PPM's direct
/// light comes from new eye rays every iteration.
/// 5: the radii from footprints (`--radius-footprints`) joined it; a
/// region's radius may be 0, not chosen yet.
/// 6: the photon sampler (`--photon-sampler`) joined it.
/// 7: the camera sampler (`--camera-sampler`) joined it.
/// 8: the specular paths (`--specular-paths`) joined it.
/// 9: the checksum after the body; the decode has a limit.
/// 10: the iteration's settings in the identity as their protobuf bytes
/// (`sppm_proto::iteration`), with `--max-photon-depth` among them.
/// 11: the numerics' version (`sppm_proto::NUMERICS_VERSION`) first in
/// the identity.
/// 12: the error statistics keep the fourth powers of the successive
/// differences (the noise estimate's degrees of freedom).
/// 13: the radius reduction's steps an iteration (`--radius-photons`)
/// joined the identity.
/// 14: `--photon-sampler auto` joined the identity, and its probe's
/// counts are kept (`sppm::sampler`).
const VERSION: u32 = 14;

/// Bytes of the checksum (BLAKE3) at the end of a file.
const CHECKSUM: usize = 32;

/// The most bytes a checkpoint's decode may claim: its regions, direct
/// light and error statistics at the largest render's region count, and
/// room for the rest.
const LIMIT: usize = sppm_proto::MAX_PIXELS as usize
    * (std::mem::size_of::<(f64, f64, [f64; 3])>()
        + std::mem::size_of::<[f64; 3]>()
        + std::mem::size_of::<crate::sppm::error::ErrorStats>())
    + (1 << 20);

/// Everything that must match for a resumed render to be the same render:
/// the coordinator's own settings, and the iteration's as the workers
/// receive them (their protobuf bytes: a setting added to the contract is
/// in the identity without a change here).
#[derive(Clone, Debug, PartialEq, bincode::Encode, bincode::Decode)]
pub struct Identity {
    /// The build's numerics (`sppm_proto::NUMERICS_VERSION`): statistics
    /// of another build's images resume into an image of neither.
    pub numerics: u32,
    pub scene_hash: [u8; 32],
    pub ppm: bool,
    pub strata: u32,
    pub photons_per_iteration: u64,
    /// Bit patterns: "the same" means the same bits.
    pub alpha: u64,
    pub radius_steps: u32,
    pub initial_radius: u64,
    /// `IterationSettings::to_bytes`.
    pub iteration: Vec<u8>,
    /// `--photon-sampler auto`'s chains (length, photons), if it is auto.
    pub auto_chains: Option<(u32, u64)>,
}

impl Identity {
    pub fn of(scene_hash: [u8; 32], s: &ProgressiveSettings) -> Identity {
        Identity {
            numerics: sppm_proto::NUMERICS_VERSION,
            scene_hash,
            ppm: s.ppm,
            strata: s.strata,
            photons_per_iteration: s.photons_per_iteration,
            alpha: s.alpha.to_bits(),
            radius_steps: s.radius_steps,
            initial_radius: s.initial_radius.to_bits(),
            iteration: s.iteration.to_bytes(),
            auto_chains: s.auto_chains.map(|c| (c.length, c.photons)),
        }
    }

    /// What differs between a checkpoint's render and this one, in words.
    pub fn differences(&self, other: &Identity) -> Vec<String> {
        let mut d = Vec::new();
        if self.numerics != other.numerics {
            d.push(format!(
                "the numerics (version {} in the checkpoint, {} now): a build whose images differ wrote it",
                self.numerics, other.numerics
            ));
        }
        if self.scene_hash != other.scene_hash {
            d.push("the scene (its content hash differs)".to_string());
        }
        if self.ppm != other.ppm {
            d.push(format!(
                "the integrator (ppm: {} in the checkpoint, {} now)",
                self.ppm, other.ppm
            ));
        }
        if self.strata != other.strata {
            d.push(format!(
                "--ppm-samples ({} in the checkpoint, {} now)",
                self.strata * self.strata,
                other.strata * other.strata
            ));
        }
        if self.photons_per_iteration != other.photons_per_iteration {
            d.push(format!(
                "--photons-per-iteration ({} in the checkpoint, {} now)",
                self.photons_per_iteration, other.photons_per_iteration
            ));
        }
        if self.alpha != other.alpha {
            d.push(format!(
                "--alpha ({} in the checkpoint, {} now)",
                f64::from_bits(self.alpha),
                f64::from_bits(other.alpha)
            ));
        }
        if self.radius_steps != other.radius_steps {
            d.push(format!(
                "--radius-photons ({} steps of the radius reduction an iteration in the checkpoint, {} now)",
                self.radius_steps, other.radius_steps
            ));
        }
        if self.initial_radius != other.initial_radius {
            d.push("--initial-radius or --radius-footprints".to_string());
        }
        if self.auto_chains != other.auto_chains {
            let said = |c: Option<(u32, u64)>| match c {
                Some((length, _)) => format!("auto, chains of {length} photons"),
                None => "not auto".to_string(),
            };
            d.push(format!(
                "--photon-sampler ({} in the checkpoint, {} now)",
                said(self.auto_chains),
                said(other.auto_chains)
            ));
        }
        if self.iteration != other.iteration {
            match (
                IterationSettings::from_bytes(&self.iteration),
                IterationSettings::from_bytes(&other.iteration),
            ) {
                (Ok(then), Ok(now)) => d.extend(then.differences(&now)),
                (Err(e), _) => d.push(format!("the iteration's settings ({e})")),
                (_, Err(e)) => d.push(format!("the iteration's settings now ({e})")),
            }
        }
        d
    }
}

/// A snapshot's first fields and the length of its regions' vector
/// (bincode writes a vector's length before its items), decoded first so
/// that another render's file is refused before its vectors are read.
#[derive(bincode::Decode)]
struct Head {
    _magic: [u8; 8],
    _version: u32,
    identity: Identity,
    _iterations: u64,
    _photons: u64,
    regions: u64,
}

#[derive(bincode::Encode, bincode::Decode)]
struct Snapshot {
    magic: [u8; 8],
    version: u32,
    identity: Identity,
    iterations: u64,
    photons: u64,
    /// (N, R2, tau) per region.
    regions: Vec<(f64, f64, [f64; 3])>,
    ld: Vec<[f64; 3]>,
    err: Vec<crate::sppm::error::ErrorStats>,
    probe: Option<crate::sppm::sampler::Probe>,
}

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: cannot write the checkpoint: {source}")]
    Write {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: cannot read the checkpoint: {message}")]
    Read { path: String, message: String },
    #[error("{path}: the checkpoint is of another render: {what}")]
    Mismatch { path: String, what: String },
}

/// Writes the statistics atomically: a temporary file beside `path`,
/// fsynced, renamed over it, and the folder fsynced.
pub fn save(path: &Path, identity: &Identity, r: &Regions) -> Result<(), CheckpointError> {
    let err = |source| CheckpointError::Write {
        path: path.display().to_string(),
        source,
    };
    let snap = Snapshot {
        magic: MAGIC,
        version: VERSION,
        identity: identity.clone(),
        iterations: r.iterations,
        photons: r.photons,
        regions: r.regions.iter().map(|g| (g.n, g.r2, g.tau)).collect(),
        ld: r.ld.clone(),
        err: r.err.clone(),
        probe: r.probe,
    };
    let mut bytes = bincode::encode_to_vec(&snap, bincode::config::standard())
        .map_err(|e| err(std::io::Error::other(e.to_string())))?;
    let sum = blake3::hash(&bytes);
    bytes.extend_from_slice(sum.as_bytes());
    let (tmp, mut f) = crate::output::temporary_beside(path).map_err(err)?;
    let written = f
        .write_all(&bytes)
        .and_then(|_| f.sync_all())
        .and_then(|_| {
            drop(f);
            std::fs::rename(&tmp, path)
        });
    if let Err(e) = written {
        // Nothing half-written is left behind.
        let _ = std::fs::remove_file(&tmp);
        return Err(err(e));
    }
    if let Some(dir) = path.parent().filter(|p| !p.as_os_str().is_empty())
        && let Ok(d) = std::fs::File::open(dir)
    {
        let _ = d.sync_all();
    }
    Ok(())
}

/// Reads a checkpoint and checks that it belongs to the render `identity`.
pub fn load(path: &Path, identity: &Identity, alpha: f64) -> Result<Regions, CheckpointError> {
    let name = path.display().to_string();
    let read = |message: String| CheckpointError::Read {
        path: name.clone(),
        message,
    };
    // A regular file of at most a checkpoint's size (a FIFO or a device
    // would be read without end).
    let meta = std::fs::metadata(path).map_err(|e| read(e.to_string()))?;
    if !meta.is_file() {
        return Err(read("not a regular file".into()));
    }
    if meta.len() > (LIMIT + CHECKSUM) as u64 {
        return Err(read(format!(
            "{} bytes, more than a checkpoint of the largest render ({} bytes)",
            meta.len(),
            LIMIT + CHECKSUM
        )));
    }
    let bytes = std::fs::read(path).map_err(|e| read(e.to_string()))?;
    decode(&bytes, &name, identity, alpha)
}

/// The identity a checkpoint's bytes say they belong to, if their head
/// decodes (checksum unchecked): the fuzz target `checkpoint` decodes each
/// input for its own identity, to reach past the identity check.
pub fn peek_identity(bytes: &[u8]) -> Option<Identity> {
    let config = bincode::config::standard().with_limit::<LIMIT>();
    let (head, _): (Head, usize) = bincode::decode_from_slice(bytes, config).ok()?;
    Some(head.identity)
}

/// [`load`] of a checkpoint's bytes, read from `name`: what the fuzz
/// target `checkpoint` feeds.
pub fn decode(
    bytes: &[u8],
    name: &str,
    identity: &Identity,
    alpha: f64,
) -> Result<Regions, CheckpointError> {
    let read = |message: String| CheckpointError::Read {
        path: name.to_string(),
        message,
    };
    // The magic and version first: another version's body may not decode.
    let ((magic, version), _): (([u8; 8], u32), usize) =
        bincode::decode_from_slice(bytes, bincode::config::standard())
            .map_err(|e| read(format!("not a checkpoint of this program ({e})")))?;
    if magic != MAGIC {
        return Err(read("not a checkpoint of this program".into()));
    }
    if version != VERSION {
        return Err(read(format!(
            "format version {version} (this program reads {VERSION})"
        )));
    }
    // The checksum over everything before it.
    let Some(body_len) = bytes.len().checked_sub(CHECKSUM) else {
        return Err(read("too short to be a checkpoint".into()));
    };
    let (body, sum) = bytes.split_at(body_len);
    if blake3::hash(body).as_bytes() != sum {
        return Err(read(
            "its checksum does not match: the file was changed or cut short".into(),
        ));
    }
    let config = bincode::config::standard().with_limit::<LIMIT>();
    let undecodable =
        |e: bincode::error::DecodeError| read(format!("not a checkpoint of this program ({e})"));
    // The identity and the regions' count before any vector is read.
    // (The magic and the version are the ones checked above.)
    let (head, _): (Head, usize) = bincode::decode_from_slice(body, config).map_err(undecodable)?;
    let diff = head.identity.differences(identity);
    if !diff.is_empty() {
        return Err(CheckpointError::Mismatch {
            path: name.to_string(),
            what: diff.join("; "),
        });
    }
    let settings = IterationSettings::from_bytes(&identity.iteration)
        .map_err(|e| read(format!("the render's own settings: {e}")))?;
    let (width, height) = (settings.width, settings.height);
    let n = width as usize * height as usize;
    if head.regions != n as u64 {
        return Err(read(format!(
            "holds {} regions for {n} pixels",
            head.regions
        )));
    }
    let (snap, used): (Snapshot, usize) =
        bincode::decode_from_slice(body, config).map_err(undecodable)?;
    if used != body.len() {
        return Err(read(format!(
            "{} bytes after the statistics",
            body.len() - used
        )));
    }
    if snap.regions.len() != n || snap.ld.len() != n || snap.err.len() != n {
        return Err(read(format!(
            "holds {} regions for {n} pixels",
            snap.regions.len()
        )));
    }
    // A region whose footprint has not chosen its radius yet (R2 = 0) has
    // taken no photons.
    let unchosen_ok = settings.footprint.is_some();
    let bad = snap.regions.iter().any(|(nn, r2, tau)| {
        let unchosen = unchosen_ok && *r2 == 0.0 && *nn == 0.0 && tau.iter().all(|t| *t == 0.0);
        !(nn.is_finite()
            && *nn >= 0.0
            && r2.is_finite()
            && (*r2 > 0.0 || unchosen)
            && tau.iter().all(|t| t.is_finite() && *t >= 0.0))
    });
    let bad_err = snap.err.iter().any(|e| {
        e.n != snap.iterations
            || !(e
                .sum
                .iter()
                .chain(&e.sum_sq)
                .chain(&e.bias)
                .chain(&e.bias_sq))
            .chain(
                e.last
                    .iter()
                    .chain(&e.last_bias)
                    .chain(&e.sum_d2)
                    .chain(&e.bias_d2),
            )
            .all(|v| v.is_finite())
    });
    if bad || bad_err || snap.ld.iter().flatten().any(|v| !v.is_finite() || *v < 0.0) {
        return Err(read("holds non-finite or negative statistics".into()));
    }
    // An auto render probes in iteration 0 and saves after it; no other
    // render has a probe.
    let auto = identity.auto_chains.is_some();
    match snap.probe {
        None if auto && snap.iterations > 0 => {
            return Err(read(
                "an auto render's checkpoint past iteration 0 without its photon probe".into(),
            ));
        }
        Some(_) if !auto => return Err(read("a photon probe in a render not auto".into())),
        Some(p) if p.visible > p.photons || p.photons == 0 => {
            return Err(read(format!(
                "its photon probe saw {} of {} photons",
                p.visible, p.photons
            )));
        }
        _ => {}
    }
    let mut r = Regions::restore(
        width,
        height,
        alpha,
        snap.regions,
        snap.ld,
        snap.iterations,
        snap.photons,
    );
    r.err = snap.err;
    r.probe = snap.probe;
    Ok(r.with_strata(identity.strata))
}
