//! The camera pass (docs/design.md, step 2): one path per pixel from
//! `(seed, camera_iteration, pixel)`, followed through delta and glossy
//! vertices to the first diffuse one, where the visible point is stored.
//! Direct light (emission along the path, next-event estimation) goes to
//! Ld, along the path of `(seed, iteration, pixel)` with light samples
//! from `(seed, iteration, pixel)`. In SPPM that is the same path. PPM
//! keeps the visible points of iteration 0 (`camera_iteration` 0) but
//! traces its Ld along a new path every iteration, so the direct light,
//! and what is seen through glass and mirrors, converges to the pixel's
//! mean instead of keeping one eye ray's value for the whole render.

use super::SppmSettings;
use crate::integrators::camera_ray_differential;
use crate::integrators::visible::{VisiblePoint, follow_to_diffuse};
use crate::sampling::{CAMERA_DIMS, LIGHT_DIMS, SobolPixel};
use crate::sampling::{Purpose, Stream};
use crate::scene::Scene;
use glam::Vec3;
use rayon::prelude::*;

/// Traces the camera path of `pixel`; returns its visible point and, if
/// `want_ld`, its Ld (else zero: next-event estimation is skipped, the
/// visible point is the same).
pub fn camera_path(
    scene: &Scene,
    s: &SppmSettings,
    camera_iteration: u64,
    iteration: u64,
    pixel: u32,
    want_ld: bool,
) -> (Vec3, Option<VisiblePoint>) {
    let mut rng = Stream::new(s.seed, Purpose::SppmCamera, camera_iteration, pixel as u64);
    let light_rng = Stream::new(s.seed, Purpose::SppmLight, iteration, pixel as u64);
    let (px, py) = (pixel % s.width, pixel / s.width);
    let size = (s.width, s.height);
    if s.camera_sobol {
        // The camera sample draws at most `CAMERA_DIMS.len()` numbers, so
        // `first` never reaches its copy of `rng`, which scatters the path.
        let (seed, p) = (s.seed, pixel as u64);
        let mut first = SobolPixel::new(seed, p, camera_iteration, CAMERA_DIMS, rng);
        let mut light_rng = SobolPixel::new(seed, p, iteration, LIGHT_DIMS, light_rng);
        let (o, d, diff) = camera_ray_differential(scene, &s.lens, size, (px, py), &mut first);
        let light = want_ld.then_some(&mut light_rng);
        follow_to_diffuse(scene, o, d, s.max_depth, &mut rng, light, pixel, Some(diff))
    } else {
        let mut light_rng = light_rng;
        let (o, d, diff) = camera_ray_differential(scene, &s.lens, size, (px, py), &mut rng);
        let light = want_ld.then_some(&mut light_rng);
        follow_to_diffuse(scene, o, d, s.max_depth, &mut rng, light, pixel, Some(diff))
    }
}

/// The camera pass over every pixel: visible points in pixel order, and
/// Ld (RGB) for the rows `ld_rows` only (next-event estimation runs for
/// those rows alone: each worker of a render owns its share of them).
pub fn camera_pass(
    scene: &Scene,
    s: &SppmSettings,
    camera_iteration: u64,
    iteration: u64,
    ld_rows: std::ops::Range<u32>,
) -> (Vec<VisiblePoint>, Vec<f32>) {
    let rows: Vec<(Vec<VisiblePoint>, Vec<f32>)> = (0..s.height)
        .into_par_iter()
        .map(|y| {
            let mut vps = Vec::with_capacity(s.width as usize);
            let want_ld = ld_rows.contains(&y);
            let mut ld = Vec::with_capacity(if want_ld { s.width as usize * 3 } else { 0 });
            for x in 0..s.width {
                let pixel = y * s.width + x;
                let (l, vp) = if want_ld && camera_iteration != iteration {
                    // PPM: Ld along this iteration's path, the point from
                    // the kept one's.
                    let (l, _) = camera_path(scene, s, iteration, iteration, pixel, true);
                    let (_, vp) = camera_path(scene, s, camera_iteration, iteration, pixel, false);
                    (l, vp)
                } else {
                    camera_path(scene, s, camera_iteration, iteration, pixel, want_ld)
                };
                if want_ld {
                    let l = if l.is_finite() { l } else { Vec3::ZERO };
                    ld.extend_from_slice(&l.to_array());
                }
                vps.extend(vp.filter(|v| v.beta.is_finite() && v.p.is_finite()));
            }
            (vps, ld)
        })
        .collect();
    let mut points = Vec::new();
    let mut ld = Vec::new();
    for (v, l) in rows {
        points.extend(v);
        ld.extend(l);
    }
    (points, ld)
}
