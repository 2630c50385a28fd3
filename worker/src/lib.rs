//! The tracing core of the renderer, and the `sppm-worker` gRPC server.
//!
//! Light transport (knows nothing of the network):
//! - [`sampling`]: counter-based random numbers keyed by `(seed, purpose, indices)`, warps, distributions.
//! - [`geometry`]: the obvhs BVH, closest hit and occlusion, robust ray offsets.
//! - [`bsdf`]: Lambert, mirror, smooth dielectric, glTF metallic-roughness.
//! - [`scene`]: glTF loading per the scene conventions: materials, textures, lights, camera.
//! - [`integrators`]: the reference path tracer (`pt`), rendering tiles.
//!
//! The network (knows no light transport beyond calling the integrators):
//! - [`service`]: the gRPC `Worker` service, its scene cache and wire conversions.

pub mod bsdf;
pub mod geometry;
pub mod integrators;
pub mod sampling;
pub mod scene;
