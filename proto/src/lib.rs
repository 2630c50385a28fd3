//! The wire between the coordinator and the workers.
//!
//! - [`pb`]: the gRPC messages and services generated from `proto/sppm.proto`.
//! - [`iteration`]: the SPPM/PPM iteration's contract, declared once: its
//!   checked settings, the fixed-point unit and the region sums, and their
//!   protobuf conversions (no network code: the worker's light transport
//!   uses these types).
//! - [`bundle`]: packing a glTF scene and every file it refers to into one
//!   [`pb::SceneBundle`], and its content hash.
//! - [`codec`]: the byte layout of every packed array (radii, direct light,
//!   radiance, deltas, photons, irradiance records), encoder beside decoder.
//! - [`token`]: the render's shared secret, checked alike on both sides,
//!   and the scheme an address may have under TLS.
//! - [`serve`]: the bounds every server of the project keeps (connections,
//!   calls a connection, keepalive).
//!
//! Neither side's logic lives here: only what both must agree on.

pub mod bundle;
pub mod codec;
pub mod iteration;
pub mod serve;
pub mod token;

/// Generated from `proto/sppm.proto` (package `sppm.v1`).
pub mod pb {
    #![allow(clippy::all, missing_docs)]
    tonic::include_proto!("sppm.v1");
}

/// Bumped whenever a message changes meaning.
pub const PROTOCOL_VERSION: u32 = 22;

/// The numerics' version: bumped whenever the bytes of a fixed render
/// change on purpose (new sampling, new sums; `tests/golden.rs` keeps each
/// version's table and fails when the table changes without a new
/// version). Workers say theirs in Hello and one that differs from the
/// coordinator's is refused (its photons would add up to neither build's
/// image); a checkpoint holds it in its identity, so a build whose images
/// differ does not resume it.
pub const NUMERICS_VERSION: u32 = 5;

/// The most pixels an image has, and the most regions an SPPM/PPM grid
/// has: 2^25, 8K UHD (7680 x 4320) and a little more. The coordinator
/// refuses larger renders before any worker starts, and a worker refuses
/// a request for one: a tile of 65536 x 32768 pixels allocated 25.7 GB,
/// and 65536 x 65536 overflowed a u32 pixel count into an empty image.
/// 2^25 pixels of RGB f32 (384 MiB) fit within [`MAX_MESSAGE_BYTES`].
pub const MAX_PIXELS: u64 = 1 << 25;

/// The most pixels along a side of an image, and regions along a side of
/// a grid.
pub const MAX_SIDE: u32 = 1 << 16;

/// The largest message either side sends or accepts: a scene bundle or a
/// tile of a 16k image fits well within it; anything larger is refused.
pub const MAX_MESSAGE_BYTES: usize = 512 * 1024 * 1024;
