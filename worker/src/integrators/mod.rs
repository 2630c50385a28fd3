//! Light transport algorithms. Each folder is one integrator (`pt`,
//! `sppm` for SPPM and PPM, `pm`); what they share sits here: the tile
//! interface, camera rays and paths, next-event estimation below,
//! [`visible`] points and [`photon`] scattering.

pub mod aov;
pub mod differential;
pub mod photon;
pub mod pm;
pub mod pt;
pub mod sppm;
pub mod visible;

#[cfg(test)]
mod tests_alpha;
#[cfg(test)]
mod tests_normal_map;
#[cfg(test)]
mod tests_shading;
#[cfg(test)]
mod tests_volume;

use crate::bsdf::Bsdf;
use crate::geometry::offset_origin;
use crate::sampling::Sampler;
use crate::sampling::{Frame, Stream, power_heuristic};
use crate::scene::{Scene, SurfacePoint};
use differential::Differential;
use glam::Vec3;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

/// A rectangle of pixels [x0, x1) x [y0, y1) of a `width` x `height` image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tile {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl Tile {
    pub fn pixel_count(&self) -> usize {
        (self.x1 - self.x0) as usize * (self.y1 - self.y0) as usize
    }
}

/// The camera ray of one sample of pixel (px, py): box-filtered jitter over
/// the pixel square (two numbers of `rng`), then a lens position (two more)
/// if the camera has an aperture.
#[inline]
pub fn camera_ray(
    scene: &Scene,
    lens: &crate::scene::camera::Lens,
    (width, height): (u32, u32),
    (px, py): (u32, u32),
    rng: &mut impl Sampler,
) -> (Vec3, Vec3) {
    let (cam, x, y, lens) = camera_sample(scene, lens, (px, py), rng);
    cam.ray(x, y, width, height, lens)
}

/// [`camera_ray`]'s ray, from the same numbers, with its differential:
/// the rays through the same lens point one pixel to the right and one
/// below.
pub fn camera_ray_differential(
    scene: &Scene,
    lens: &crate::scene::camera::Lens,
    (width, height): (u32, u32),
    (px, py): (u32, u32),
    rng: &mut impl Sampler,
) -> (Vec3, Vec3, Differential) {
    let (cam, x, y, lens) = camera_sample(scene, lens, (px, py), rng);
    let (o, d) = cam.ray(x, y, width, height, lens);
    let diff = Differential {
        x: cam.ray(x + 1.0, y, width, height, lens),
        y: cam.ray(x, y + 1.0, width, height, lens),
    };
    (o, d, diff)
}

/// A camera sample's numbers: the position in the image, then the lens
/// point (none without an aperture), with the camera they are for.
#[inline]
fn camera_sample(
    scene: &Scene,
    lens: &crate::scene::camera::Lens,
    (px, py): (u32, u32),
    rng: &mut impl Sampler,
) -> (crate::scene::camera::Camera, f32, f32, glam::Vec2) {
    let j = rng.next_2d();
    let cam = scene.camera.with_lens(lens);
    let lens = if cam.has_aperture() {
        rng.next_2d()
    } else {
        glam::Vec2::ZERO
    };
    (cam, px as f32 + j.x, py as f32 + j.y, lens)
}

/// Samples of one pixel between two looks at the cancellation flag.
const CANCEL_EVERY: u32 = 256;

/// Renders a tile with `spp` calls of `sample(px, py, k)` per pixel, rows
/// in parallel: row-major RGB means, and the count of samples whose value
/// was not finite (dropped, so that one bad path cannot poison the image).
/// `None` once `cancel` is raised (looked at every [`CANCEL_EVERY`]
/// samples): the caller is gone, and a tile of 100,000 samples a pixel
/// kept the cores busy for minutes after.
pub fn render_tile_with(
    tile: Tile,
    spp: u32,
    cancel: &AtomicBool,
    sample: impl Fn(u32, u32, u32) -> Vec3 + Sync,
) -> Option<(Vec<f32>, u64)> {
    render_tile_channels(tile, spp, cancel, |px, py, k| sample(px, py, k).to_array())
}

/// [`render_tile_with`] for samples of `N` numbers (the denoiser's guides
/// take 8): each pixel's means, `N` floats, summed in f64 in sample order.
pub fn render_tile_channels<const N: usize>(
    tile: Tile,
    spp: u32,
    cancel: &AtomicBool,
    sample: impl Fn(u32, u32, u32) -> [f32; N] + Sync,
) -> Option<(Vec<f32>, u64)> {
    let w = (tile.x1 - tile.x0) as usize;
    let mut out = vec![0f32; tile.pixel_count() * N];
    let dropped: u64 = out
        .par_chunks_mut(w * N)
        .enumerate()
        .map(|(row, out)| {
            let py = tile.y0 + row as u32;
            let mut dropped = 0;
            for (i, px) in (tile.x0..tile.x1).enumerate() {
                let mut sum = [0f64; N];
                for k in 0..spp {
                    if k % CANCEL_EVERY == 0 && cancel.load(Ordering::Relaxed) {
                        return 0;
                    }
                    let v = sample(px, py, k);
                    if v.iter().all(|c| c.is_finite()) {
                        sum.iter_mut().zip(v).for_each(|(s, c)| *s += c as f64);
                    } else {
                        dropped += 1;
                    }
                }
                let n = spp.max(1) as f64;
                for (o, s) in out[i * N..i * N + N].iter_mut().zip(sum) {
                    *o = (s / n) as f32;
                }
            }
            dropped
        })
        .sum();
    (!cancel.load(Ordering::Relaxed)).then_some((out, dropped))
}

/// The frame in which a material's BSDF sees a path arriving along `-wo`:
/// the shading normal `sp.ns` of the front, flipped towards `wo` for
/// double-sided materials (the dielectric keeps the front as +z), or `None`
/// on the back of a one-sided opaque surface (a black absorber). The side
/// is the geometry's. Where `wo` is below the shading normal's horizon
/// while above the geometric one (a smooth normal bent away from the
/// viewer, at silhouettes) the geometric normal is the frame: the BSDFs
/// expect `wo` above their surface, and the sides must agree (the choice
/// pbrt-v3 makes by testing reflection against `ng`, docs/design.md,
/// "Shading normals").
#[inline]
pub fn shading_normal(
    bsdf: &Bsdf,
    sp: &SurfacePoint,
    wo: Vec3,
    double_sided: bool,
) -> Option<Vec3> {
    let front = wo.dot(sp.ng) > 0.0;
    let (ng, ns) = if bsdf.two_sided_interface() || front {
        (sp.ng, sp.ns)
    } else if double_sided {
        (-sp.ng, -sp.ns)
    } else {
        return None;
    };
    if ns == ng || (wo.dot(ns) > 0.0) == (wo.dot(ng) > 0.0) {
        Some(ns)
    } else {
        Some(ng)
    }
}

/// The geometric normal `ng` turned to the side of the frame's normal `n`.
#[inline]
pub fn facing(ng: Vec3, n: Vec3) -> Vec3 {
    if ng.dot(n) < 0.0 { -ng } else { ng }
}

/// Whether a direction `wi` sampled in the frame of normal `n` leaves the
/// surface of geometric normal `ng` on the side the frame meant:
/// reflection in the frame (`wo` and `wi` on one side of `n`) must be
/// reflection in the geometry, transmission transmission. With a shading
/// normal they can disagree; such a path would go through an opaque
/// surface or reflect off the inside of glass, so it ends (no light leaks
/// through a surface whose shading normal points the other way). Always
/// true where `n` is `ng` or `-ng`.
#[inline]
pub fn leaves_as_sampled(ng: Vec3, n: Vec3, wo: Vec3, wi: Vec3) -> bool {
    if n == ng || n == -ng {
        return true;
    }
    let geometric = (wi.dot(ng) > 0.0) == (wo.dot(ng) > 0.0);
    let shading = (wi.dot(n) > 0.0) == (wo.dot(n) > 0.0);
    geometric == shading
}

/// Depth from which Russian roulette may end a camera path.
const RR_DEPTH: u32 = 3;
/// Largest survival probability: keeps paths in white enclosures finite
/// while leaving an albedo-0.99 furnace's throughput constant (a smaller
/// cap such as 0.95 makes its estimator's variance infinite).
const RR_MAX_SURVIVAL: f32 = 0.999;

/// Russian roulette on a camera path after `depth` bounces: survives with
/// the throughput's largest channel as probability (capped), and rescales
/// `beta` so the estimate stays unbiased. False: the path ends.
#[inline]
pub fn survives(beta: &mut Vec3, depth: u32, u: f32) -> bool {
    if depth < RR_DEPTH {
        return true;
    }
    let q = beta.max_element().min(RR_MAX_SURVIVAL);
    if !(u < q) {
        return false;
    }
    *beta /= q;
    true
}

/// The state of a camera path between vertices (path tracer and SPPM's
/// camera pass share it).
#[derive(Clone, Copy, Debug)]
pub struct CameraPath {
    pub o: Vec3,
    pub d: Vec3,
    /// Throughput so far.
    pub beta: Vec3,
    /// The last scattering was a delta lobe (or there was none yet).
    pub specular: bool,
    pub prev_pdf: f32,
    pub prev_p: Vec3,
    /// Scattering events so far.
    pub depth: u32,
}

impl CameraPath {
    pub fn new(o: Vec3, d: Vec3) -> CameraPath {
        CameraPath {
            o,
            d,
            beta: Vec3::ONE,
            specular: true,
            prev_pdf: 0.0,
            prev_p: o,
            depth: 0,
        }
    }

    /// Emission at `sp`, weighted for how the path got there.
    #[inline]
    pub fn emitted(&self, scene: &Scene, sp: &SurfacePoint) -> Vec3 {
        let from = (!self.specular).then_some((self.prev_p, self.prev_pdf));
        self.beta * emitted(scene, sp, -self.d, from)
    }

    /// Samples the BSDF at `sp` (three numbers) and moves the path on, then
    /// Russian roulette (one more number). False: the path ends.
    #[inline]
    pub fn scatter(
        &mut self,
        bsdf: &Bsdf,
        frame: &Frame,
        wo: Vec3,
        sp: &SurfacePoint,
        rng: &mut Stream,
    ) -> bool {
        let (u_lobe, u_dir) = (rng.next_f32(), rng.next_2d());
        let Some(bs) = bsdf.sample(wo, u_dir, u_lobe) else {
            return false;
        };
        let wi = frame.to_world(bs.wi);
        if !leaves_as_sampled(sp.ng, frame.n, frame.to_world(wo), wi) {
            return false;
        }
        self.beta *= bs.weight;
        self.specular = bs.delta;
        self.prev_pdf = bs.pdf;
        self.prev_p = sp.p;
        self.o = offset_origin(sp.p, sp.ng, wi, sp.offset);
        self.d = wi;
        self.depth += 1;
        survives(&mut self.beta, self.depth, rng.next_f32())
    }
}

/// Radiance emitted towards `wo` at a surface point, weighted by the power
/// heuristic against next-event estimation when the path got here by BSDF
/// sampling from `from = (previous vertex, its BSDF pdf)`; unweighted when
/// it came straight from the camera or through a delta lobe (`None`), which
/// next-event estimation cannot sample.
#[inline]
pub fn emitted(scene: &Scene, sp: &SurfacePoint, wo: Vec3, from: Option<(Vec3, f32)>) -> Vec3 {
    let mat = scene.material_of(sp.tri);
    if !mat.is_emissive() {
        return Vec3::ZERO;
    }
    let le = mat.emitted(&scene.textures, sp.uv, wo.dot(sp.ng) > 0.0);
    match from {
        Some((prev_p, prev_pdf)) if le != Vec3::ZERO => {
            le * power_heuristic(prev_pdf, scene.lights.pdf_area(scene, sp.tri, prev_p, sp.p))
        }
        _ => le,
    }
}

/// Next-event estimation at a non-delta vertex: one light sample (three
/// random numbers, always drawn), its shadow ray, and f |cos| Li / pdf,
/// weighted by the power heuristic against BSDF sampling when `mis` (the
/// path goes on and may hit the same light), or not at all when the path
/// stops here (SPPM's visible point). `wo` is in `frame`'s local coordinates.
///
/// `camera_side`: the vertex is on the camera's side of SPPM's split, at
/// or before the path's first diffuse vertex; there the shadow ray leaves
/// from the smooth surface (`Scene::shadow_origin`). Past it, photons carry
/// the light in SPPM, PPM and pm, and they leave from the facet, so the
/// path tracer's shadow rays do too: the integrators then still estimate
/// one and the same transport.
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn next_event(
    scene: &Scene,
    sp: &SurfacePoint,
    frame: &Frame,
    wo: Vec3,
    bsdf: &Bsdf,
    rng: &mut impl Sampler,
    mis: bool,
    camera_side: bool,
) -> Vec3 {
    let u_light = rng.next_f32();
    let u_point = rng.next_2d();
    let Some(ls) = scene.lights.sample(scene, sp.p, u_light, u_point) else {
        return Vec3::ZERO;
    };
    let wi = frame.to_local(ls.wi);
    let f = bsdf.eval(wo, wi) * wi.z.abs();
    if f == Vec3::ZERO || !leaves_as_sampled(sp.ng, frame.n, frame.to_world(wo), ls.wi) {
        return Vec3::ZERO;
    }
    // From the smooth surface, where the vertex normals describe one.
    let p = if camera_side {
        scene.shadow_origin(sp, ls.wi)
    } else {
        sp.p
    };
    let origin = offset_origin(p, sp.ng, ls.wi, sp.offset);
    let to = ls.target - origin;
    let dist = to.length();
    if !(dist > 0.0) || !scene.unoccluded(origin, to / dist, dist) {
        return Vec3::ZERO;
    }
    let w = if ls.delta || !mis {
        1.0
    } else {
        power_heuristic(ls.pdf, bsdf.pdf(wo, wi))
    };
    f * ls.li * (w / ls.pdf)
}
