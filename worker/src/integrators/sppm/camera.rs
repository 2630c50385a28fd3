//! The camera pass (design step 2): one path per pixel from
//! `(seed, camera_iteration, pixel)`, followed through delta and glossy
//! vertices to the first diffuse one, where the visible point is stored.
//! Direct light (emission along the path, next-event estimation) goes to
//! Ld; its light samples come from `(seed, iteration, pixel)`, so PPM,
//! whose camera paths stay those of iteration 0, still refines Ld with
//! every iteration instead of keeping one light sample per pixel.

use super::SppmSettings;
use crate::bsdf::Bsdf;
use crate::integrators::{CameraPath, camera_ray, next_event, shading_normal};
use crate::sampling::{Frame, Purpose, Stream};
use crate::scene::Scene;
use glam::Vec3;
use rayon::prelude::*;

/// Where a camera path met the first diffuse surface.
#[derive(Clone, Copy, Debug)]
pub struct VisiblePoint {
    pub p: Vec3,
    /// Shading normal on the side the camera path arrived from.
    pub n: Vec3,
    /// Direction back along the camera path (world).
    pub wo: Vec3,
    pub bsdf: Bsdf,
    /// Geometric normal and ray-offset scale, for rays leaving the point.
    pub ng: Vec3,
    pub offset: f32,
    /// Camera path throughput up to here.
    pub beta: Vec3,
    /// The region (pixel) it belongs to.
    pub pixel: u32,
}

/// Traces the camera path of `pixel`; returns its Ld and visible point.
pub fn camera_path(
    scene: &Scene,
    s: &SppmSettings,
    camera_iteration: u64,
    iteration: u64,
    pixel: u32,
) -> (Vec3, Option<VisiblePoint>) {
    let mut rng = Stream::new(s.seed, Purpose::SppmCamera, camera_iteration, pixel as u64);
    let mut light_rng = Stream::new(s.seed, Purpose::SppmLight, iteration, pixel as u64);
    let (px, py) = (pixel % s.width, pixel / s.width);
    let (o, d) = camera_ray(scene, &s.lens, (s.width, s.height), (px, py), &mut rng);
    follow_to_diffuse(scene, o, d, s.max_depth, &mut rng, &mut light_rng, pixel)
}

/// Follows a camera ray from `o` along `d` through delta and glossy
/// vertices to the first diffuse one (or a glossy one where `max_depth`
/// ends the path); returns the direct light gathered on the way and the
/// visible point. `rng` scatters the path, `light_rng` samples the lights.
/// Shared with classic photon mapping, whose first diffuse vertex is where
/// the photon maps are queried.
pub fn follow_to_diffuse(
    scene: &Scene,
    o: Vec3,
    d: Vec3,
    max_depth: u32,
    rng: &mut Stream,
    light_rng: &mut Stream,
    pixel: u32,
) -> (Vec3, Option<VisiblePoint>) {
    let mut ld = Vec3::ZERO;
    let mut path = CameraPath::new(o, d);
    while let Some(hit) = scene.accel.intersect(path.o, path.d, f32::INFINITY) {
        let sp = scene.surface(&hit);
        let mat = scene.material_of(hit.tri);
        let wo_world = -path.d;

        // Emission seen along the path, MIS-weighted like the path tracer.
        ld += path.emitted(scene, &sp);
        let bsdf = mat.bsdf(&scene.textures, sp.uv);
        let Some(n) = shading_normal(&bsdf, sp.ng, wo_world, mat.double_sided) else {
            break;
        };
        let frame = Frame::new(n);
        let wo = frame.to_local(wo_world);
        let last = max_depth_reached(max_depth, path.depth + 1);

        // A diffuse vertex (or a glossy one where the depth budget ends)
        // becomes the visible point; its direct light is NEE alone, since
        // the path stops and cannot hit the light by BSDF sampling.
        if !bsdf.is_delta() && (!bsdf.is_glossy() || last) {
            ld += path.beta * next_event(scene, &sp, &frame, wo, &bsdf, light_rng, false);
            let vp = VisiblePoint {
                p: sp.p,
                n,
                wo: wo_world,
                bsdf,
                ng: sp.ng,
                offset: sp.offset,
                beta: path.beta,
                pixel,
            };
            return (ld, Some(vp));
        }
        if !bsdf.is_delta() {
            ld += path.beta * next_event(scene, &sp, &frame, wo, &bsdf, light_rng, true);
        }
        if last || !path.scatter(&bsdf, &frame, wo, &sp, rng) {
            break;
        }
    }
    (ld, None)
}

#[inline]
fn max_depth_reached(max_depth: u32, depth: u32) -> bool {
    max_depth > 0 && depth >= max_depth
}

/// The camera pass over every pixel: visible points in pixel order, and
/// Ld (RGB) for the rows `ld_rows` only.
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
                let (l, vp) = camera_path(scene, s, camera_iteration, iteration, y * s.width + x);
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
