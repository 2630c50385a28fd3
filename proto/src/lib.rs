//! The wire between the coordinator and the workers.
//!
//! - [`pb`]: the gRPC messages and services generated from `proto/sppm.proto`.
//! - [`bundle`]: packing a glTF scene and every file it refers to into one
//!   [`pb::SceneBundle`], and its content hash.
//!
//! Neither side's logic lives here: only what both must agree on.

pub mod bundle;

/// Generated from `proto/sppm.proto` (package `sppm.v1`).
pub mod pb {
    #![allow(clippy::all, missing_docs)]
    tonic::include_proto!("sppm.v1");
}

/// Bumped whenever a message changes meaning.
pub const PROTOCOL_VERSION: u32 = 2;

/// Bytes of one photon in `StoredPhotons` and `PhotonMaps`.
pub const PHOTON_BYTES: usize = 28;
/// Bytes of one irradiance record in `RecordBatch` and `RecordLevel`.
pub const RECORD_BYTES: usize = 112;

/// The largest message either side sends or accepts: a scene bundle or a
/// tile of a 16k image fits well within it; anything larger is refused.
pub const MAX_MESSAGE_BYTES: usize = 512 * 1024 * 1024;
