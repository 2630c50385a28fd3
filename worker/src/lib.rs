//! The tracing core of the renderer, and the `sppm-worker` gRPC server.
//!
//! Light transport (knows nothing of the network):
//! - [`sampling`]: counter-based random numbers keyed by `(seed, purpose, indices)`, warps, distributions;
//!   `qmc`: the `Sampler` a photon draws from (its stream, or scrambled Sobol numbers first).
//! - [`geometry`]: the obvhs BVH, closest hit and occlusion, robust ray offsets.
//! - [`bsdf`]: Lambert, mirror, smooth dielectric, glTF metallic-roughness.
//! - [`scene`]: glTF loading per docs/scene-conventions.md: materials, textures, lights, camera.
//! - [`integrators`]: the reference path tracer (`pt`, in tiles), SPPM/PPM
//!   (`sppm`: camera pass, visible-point grid, photon batches, adaptive
//!   photon chains) and classic
//!   photon mapping (`pm`: maps, gathering, irradiance cache); what they
//!   share (camera paths and their ray differentials, visible points with
//!   their footprints, photon scattering) at the top.
//!
//! The network (knows no light transport beyond calling the integrators):
//! - [`service`]: the gRPC `Worker` service and its scene cache; one module
//!   per integrator's RPCs (`pt`, `sppm`, `pm`) with their checked wire
//!   conversions.

// `!(x > 0.0)` is how this crate says "not positive, or NaN": it is meant.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod bsdf;
pub mod geometry;
pub mod integrators;
pub mod sampling;
pub mod scene;
pub mod service;
