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
//! A pixel whose centre ray meets a mirror or glass first, or that sees a
//! light straight, averages the emission seen straight and along mirrors
//! and glass over `specular_paths` rays and its eye rays ([`more_chains`]);
//! one at a light's edge, seen straight or along mirrors and glass, over
//! `edge_paths` ([`chain_paths`]).
//! With `eye_rays` over 1 (big iterations), every pixel traces that many
//! camera paths ([`eye_ray`]): its Ld is their mean, and the first
//! `eye_points` leave a visible point each in the pixel's region, whose
//! sums the coordinator divides by their number.

use super::{IterationSettings, Sequence};
use crate::geometry::Hit;
use crate::integrators::visible::{
    Traced, VisiblePoint, delta_chain_emission, follow_to_diffuse_parts,
};
use crate::integrators::{camera_ray, camera_ray_differential};
use crate::sampling::{CAMERA_DIMS, EXTRA_CAMERA_DIMS, LIGHT_DIMS, SobolPixel};
use crate::sampling::{EYE_CAMERA_DIMS, EYE_LIGHT_DIMS, PixelDims};
use crate::sampling::{Purpose, Stream};
use crate::scene::Scene;
use glam::{Vec2, Vec3};
use rayon::prelude::*;

/// Traces the camera path of `pixel`; returns its visible point and, if
/// `want_ld`, its Ld with the Ld's delta-chain part apart (else both zero:
/// next-event estimation is skipped, the visible point is the same).
pub fn camera_path(
    scene: &Scene,
    s: &IterationSettings,
    camera_iteration: u64,
    iteration: u64,
    pixel: u32,
    want_ld: bool,
) -> Traced {
    if s.eye_rays > 1 {
        // More than one eye ray: this path is ray 0 of them.
        return eye_ray(scene, s, (camera_iteration, iteration), pixel, 0, want_ld);
    }
    let rng = Stream::new(s.seed, Purpose::SppmCamera, camera_iteration, pixel as u64);
    let light_rng = Stream::new(s.seed, Purpose::SppmLight, iteration, pixel as u64);
    let points = ((camera_iteration, iteration), (CAMERA_DIMS, LIGHT_DIMS));
    trace_from(scene, s, pixel, points, (rng, light_rng), want_ld)
}

/// Eye ray `ray` of `pixel` with `s.eye_rays` over 1: its path from
/// `(seed, camera_iteration, pixel * 256 + ray)`, its light samples from
/// `(seed, iteration, pixel * 256 + ray)` and, with Sobol camera samples,
/// for a ray that leaves a point (`ray < eye_points`) points `iteration *
/// eye_points + ray` of the pixel's first sequences, for the others
/// points `iteration * (eye_rays - eye_points) + ray - eye_points` of
/// sequences of their own ([`EYE_CAMERA_DIMS`]): each set stratified over
/// the whole render as a pixel's one ray an iteration is with one eye ray.
/// (SPPM: the two iterations are one; PPM keeps iteration 0's point and
/// traces its Ld along new rays.)
pub fn eye_ray(
    scene: &Scene,
    s: &IterationSettings,
    (camera_iteration, iteration): (u64, u64),
    pixel: u32,
    ray: u32,
    want_ld: bool,
) -> Traced {
    let index = (pixel as u64) << 8 | ray as u64;
    let rng = Stream::new(s.seed, Purpose::SppmEyeRay, camera_iteration, index);
    let light_rng = Stream::new(s.seed, Purpose::SppmEyeLight, iteration, index);
    // The rays that leave points stratified among themselves over the
    // render, and the others among themselves.
    let (dims, (j, r)) = if ray < s.eye_points {
        ((CAMERA_DIMS, LIGHT_DIMS), (s.eye_points, ray))
    } else {
        let others = (s.eye_rays - s.eye_points, ray - s.eye_points);
        ((EYE_CAMERA_DIMS, EYE_LIGHT_DIMS), others)
    };
    let k = |i: u64| i * j as u64 + r as u64;
    let points = (k(camera_iteration), k(iteration));
    trace_from(scene, s, pixel, (points, dims), (rng, light_rng), want_ld)
}

/// A camera path of `pixel` from its streams, with Sobol camera samples
/// from points `(camera, light)` of the pixel's sequences `dims`.
fn trace_from(
    scene: &Scene,
    s: &IterationSettings,
    pixel: u32,
    ((camera, light), (camera_dims, light_dims)): ((u64, u64), (PixelDims, PixelDims)),
    (mut rng, light_rng): (Stream, Stream),
    want_ld: bool,
) -> Traced {
    let (px, py) = (pixel % s.width, pixel / s.width);
    let size = (s.width, s.height);
    if s.camera_sampler == Sequence::Sobol {
        // The camera sample draws at most `CAMERA_DIMS.len()` numbers, so
        // `first` never reaches its copy of `rng`, which scatters the path.
        let (seed, p) = (s.seed, pixel as u64);
        let mut first = SobolPixel::new(seed, p, camera, camera_dims, rng);
        let mut light_rng = SobolPixel::new(seed, p, light, light_dims, light_rng);
        let (o, d, diff) = camera_ray_differential(scene, &s.lens, size, (px, py), &mut first);
        let light = want_ld.then_some(&mut light_rng);
        follow_to_diffuse_parts(scene, o, d, s.max_depth, &mut rng, light, pixel, Some(diff))
    } else {
        let mut light_rng = light_rng;
        let (o, d, diff) = camera_ray_differential(scene, &s.lens, size, (px, py), &mut rng);
        let light = want_ld.then_some(&mut light_rng);
        follow_to_diffuse_parts(scene, o, d, s.max_depth, &mut rng, light, pixel, Some(diff))
    }
}

/// The ray through the image point (x, y) (in pixels) and the lens's
/// centre: the pixel tests' rays, fixed for the render.
fn centre_ray(scene: &Scene, s: &IterationSettings, x: f32, y: f32) -> (Vec3, Vec3) {
    let cam = scene.camera.with_lens(&s.lens);
    let lens = if cam.has_aperture() {
        Vec2::splat(0.5)
    } else {
        Vec2::ZERO
    };
    cam.ray(x, y, s.width, s.height, lens)
}

/// Whether the ray through the centre of `pixel` (and of the lens) first
/// meets a delta surface (mirror, glass). Such a pixel averages its direct
/// light over `s.specular_paths` paths. The test is a fixed function of
/// the pixel, not of its iteration's path: choosing by the path itself
/// would weight the paths that met glass differently from those that did
/// not, and bias the mean.
pub fn sees_delta_first(scene: &Scene, s: &IterationSettings, pixel: u32) -> bool {
    let (x, y) = ((pixel % s.width) as f32, (pixel / s.width) as f32);
    let (o, d) = centre_ray(scene, s, x + 0.5, y + 0.5);
    scene
        .intersect(o, d, f32::INFINITY)
        .is_some_and(|hit| is_delta_at(scene, &hit))
}

/// Whether the surface `hit` met scatters by a delta lobe there (its
/// textures read at the hit): [`sees_delta_first`]'s test of the centre ray.
fn is_delta_at(scene: &Scene, hit: &Hit) -> bool {
    let uv = scene.surface(hit).uv;
    scene
        .material_of(hit.tri)
        .bsdf(&scene.textures, uv)
        .is_delta()
}

/// Whether some of `pixel` sees an emitter straight: a 3 x 3 grid of
/// rays through the lens centre, at the pixel's corners, edge midpoints
/// and centre, meets an emissive surface first. Such a pixel's Ld is the
/// light's coverage of the pixel, one eye ray an iteration finding it or
/// not; at a bright light's edge that is the image's largest error (the
/// caustic's light: 3 blocks of 1,024 hold 60-77% of its squared block
/// error), and it falls with the eye rays, not the photons. A light
/// smaller than half a pixel between the rays is missed, which costs
/// only the variance the test would have taken out.
pub fn sees_light(scene: &Scene, s: &IterationSettings, pixel: u32) -> bool {
    let (x, y) = ((pixel % s.width) as f32, (pixel / s.width) as f32);
    GRID.iter().any(|&(dx, dy)| {
        let (o, d) = centre_ray(scene, s, x + dx, y + dy);
        scene
            .intersect(o, d, f32::INFINITY)
            .is_some_and(|hit| scene.material_of(hit.tri).is_emissive())
    })
}

/// Whether `pixel` averages its Ld's delta-chain part (the emission seen
/// straight or through mirrors and glass) over `s.specular_paths` rays:
/// it sees a mirror or glass first ([`sees_delta_first`]) or an emitter
/// straight ([`sees_light`]). Both are fixed functions of the pixel.
pub fn gives_more_rays(scene: &Scene, s: &IterationSettings, pixel: u32) -> bool {
    sees_delta_first(scene, s, pixel) || sees_light(scene, s, pixel)
}

/// The image points of a pixel's test rays, from its corner: its corners,
/// edge midpoints and centre, row by row.
const GRID: [(f32, f32); 9] = [
    (0.0, 0.0),
    (0.5, 0.0),
    (1.0, 0.0),
    (0.0, 0.5),
    (0.5, 0.5),
    (1.0, 0.5),
    (0.0, 1.0),
    (0.5, 1.0),
    (1.0, 1.0),
];

/// The index of the pixel's centre in [`GRID`].
const CENTRE: usize = 4;

/// Chains each test ray follows, each with its own lobe choices at glass:
/// one found a glass pixel's rare path to the light too seldom (on the
/// caustic at 512², the light seen through the sphere's top kept 23-26%
/// of the image's squared block error, the light left out; with 4, 9-17%).
const TEST_CHAINS: usize = 4;

/// The camera rays over which `pixel` averages its Ld's delta-chain part
/// an iteration (1: its eye rays' own): `s.edge_paths` (if more than
/// `s.specular_paths`) at a light's edge, where the chains of the
/// [`GRID`]'s rays through the lens centre are not all the same (a light
/// seen straight or along mirrors and glass over part of the pixel: its
/// value is the light's coverage, which falls only with the rays);
/// else `s.specular_paths` where [`gives_more_rays`]. The grid's chains
/// ([`TEST_CHAINS`] a ray, 36 in all) draw their mirror and glass lobes
/// from `(seed, 0, pixel * 64 + chain)` (purpose `SppmPixelTest`), so the
/// answer is a fixed function of the pixel, as it must be to keep the
/// mean: choosing by the iteration's own paths would weight them apart.
/// Its cost is nine rays a pixel, and the 36 chains where one of the rays
/// meets a mirror, glass or a light (once a render: `DeltaPixels`; on the
/// caustic at 512², some 1 s of a core).
pub fn chain_paths(scene: &Scene, s: &IterationSettings, pixel: u32) -> u32 {
    let (x, y) = ((pixel % s.width) as f32, (pixel / s.width) as f32);
    let rays = GRID.map(|(dx, dy)| centre_ray(scene, s, x + dx, y + dy));
    let (mut light, mut delta, mut centre_delta) = (false, false, false);
    for (i, &(o, d)) in rays.iter().enumerate() {
        if let Some(hit) = scene.intersect(o, d, f32::INFINITY) {
            let m = scene.material_of(hit.tri);
            light |= m.is_emissive();
            delta |= m.kind.is_delta();
            // The centre ray is `sees_delta_first`'s: its answer, without
            // tracing that ray again.
            centre_delta |= i == CENTRE && is_delta_at(scene, &hit);
        }
    }
    let (p, edge) = (s.specular_paths, s.edge_paths);
    if edge > p && (light || delta) {
        let chain = |k: usize| {
            let (o, d) = rays[k % GRID.len()];
            let index = (pixel as u64) << 6 | k as u64;
            let mut rng = Stream::new(s.seed, Purpose::SppmPixelTest, 0, index);
            finite(delta_chain_emission(scene, o, d, s.max_depth, &mut rng))
        };
        let mut chains = (0..GRID.len() * TEST_CHAINS).map(chain);
        let first = chains.next();
        if chains.any(|c| Some(c) != first) {
            return edge;
        }
    }
    // The centre's test is `sees_delta_first`'s; a light seen by any ray
    // is `sees_light`'s.
    if p > 1 && (light || centre_delta) {
        p
    } else {
        1
    }
}

/// The delta-chain parts (emission seen straight or through mirrors and
/// glass) of `paths - 1` more camera rays of a pixel that gives more rays
/// ([`chain_paths`]), added in turn to `chains` (the sum of its eye rays'
/// own chains). Each chain is an unbiased estimate of that
/// part of the pixel, so the mean of all of them is one with 1 / (eye
/// rays + paths - 1) of one's variance. What it is for: a small light seen
/// through glass covers a small part of such a pixel, and one path an
/// iteration finds it as a rare, bright hit (a Poisson count over the
/// render); more rays multiply the hits. They follow the delta chain
/// alone, the cheap part. Their numbers come from `(seed, iteration,
/// pixel * 256 + ray)` (and, with Sobol camera samples, from the pixel's
/// own further sequences, indexed by `iteration * (paths - 1) + ray - 1`,
/// so that they are stratified over the render).
fn more_chains(
    scene: &Scene,
    s: &IterationSettings,
    (iteration, pixel, paths): (u64, u32, u32),
    chains: Vec3,
) -> Vec3 {
    let (px, py) = (pixel % s.width, pixel / s.width);
    let size = (s.width, s.height);
    let extra = paths - 1;
    let mut chains = chains;
    for ray in 1..=extra {
        let index = (pixel as u64) << 8 | ray as u64;
        let mut rng = Stream::new(s.seed, Purpose::SppmLdPath, iteration, index);
        let (o, d) = if s.camera_sampler == Sequence::Sobol {
            let k = iteration * extra as u64 + (ray - 1) as u64;
            let mut first = SobolPixel::new(s.seed, pixel as u64, k, EXTRA_CAMERA_DIMS, rng);
            camera_ray(scene, &s.lens, size, (px, py), &mut first)
        } else {
            camera_ray(scene, &s.lens, size, (px, py), &mut rng)
        };
        chains += finite(delta_chain_emission(scene, o, d, s.max_depth, &mut rng));
    }
    chains
}

/// A path's Ld, or zero if it is not finite (one bad path must not poison
/// the pixel).
#[inline]
fn finite(l: Vec3) -> Vec3 {
    if l.is_finite() { l } else { Vec3::ZERO }
}

/// The `s.eye_rays` camera paths of `pixel`: the first `s.eye_points`'
/// visible points pushed onto `vps` if `want_points`, and if `want_ld` the
/// mean of their Ld (else zero). Each path's Ld is an unbiased estimate of
/// the pixel's, so their mean has 1 / eye_rays of one's variance. Where
/// the pixel gives P rays over 1 (`chain_paths`, asked only if `want_ld`:
/// [`chain_paths`]), the Ld's delta-chain part is instead the mean of
/// every eye ray's chain and the P - 1 more rays' ([`more_chains`]), and
/// the rest the eye rays' mean.
fn pixel_rays(
    scene: &Scene,
    s: &IterationSettings,
    (camera_iteration, iteration): (u64, u64),
    pixel: u32,
    (want_ld, want_points): (bool, bool),
    chain_paths: impl Fn() -> u32,
    vps: &mut Vec<VisiblePoint>,
) -> Vec3 {
    // The first as it is (0 + x would turn a -0 into +0).
    let add = |sum: &mut Option<Vec3>, l: Vec3| *sum = Some(sum.map_or(l, |a| a + l));
    let paths = if want_ld { chain_paths() } else { 1 };
    let delta = paths > 1;
    // The Ld (its part off the delta chain if `delta`), and the chains.
    let (mut sum, mut chains): (Option<Vec3>, Option<Vec3>) = (None, None);
    // A ray past the points gives only Ld: where this worker does not own
    // the pixel's Ld it gives nothing, so it is not traced (each ray has
    // streams of its own, so the others are the same bits).
    let rays = if want_ld {
        s.eye_rays
    } else {
        s.eye_points.min(s.eye_rays)
    };
    for ray in 0..rays {
        let path = |camera: u64, want: bool| {
            if s.eye_rays == 1 {
                camera_path(scene, s, camera, iteration, pixel, want)
            } else {
                eye_ray(scene, s, (camera, iteration), pixel, ray, want)
            }
        };
        let (t, vp) = if want_ld && camera_iteration != iteration {
            // PPM: Ld along this iteration's path, the point from the kept
            // one's.
            let t = path(iteration, true);
            (
                t,
                want_points
                    .then(|| path(camera_iteration, false).vp)
                    .flatten(),
            )
        } else {
            let t = path(camera_iteration, want_ld);
            (t, t.vp)
        };
        if delta {
            add(&mut sum, finite(t.ld - t.chain));
            add(&mut chains, finite(t.chain));
        } else if want_ld {
            add(&mut sum, finite(t.ld));
        }
        if want_points && ray < s.eye_points {
            vps.extend(vp.filter(|v| v.beta.is_finite() && v.p.is_finite()));
        }
    }
    let k = s.eye_rays;
    let ld = match sum {
        Some(l) if k > 1 => l / k as f32,
        Some(l) => l,
        None => return Vec3::ZERO,
    };
    match chains {
        Some(c) if delta => {
            let n = (paths + k - 1) as f32;
            ld + more_chains(scene, s, (iteration, pixel, paths), c) / n
        }
        _ => ld,
    }
}

/// The camera pass over every pixel: visible points in pixel order, and
/// Ld (RGB) for the rows `ld_rows` only (next-event estimation runs for
/// those rows alone: each worker of a render owns its share of them).
pub fn camera_pass(
    scene: &Scene,
    s: &IterationSettings,
    camera_iteration: u64,
    iteration: u64,
    ld_rows: std::ops::Range<u32>,
) -> (Vec<VisiblePoint>, Vec<f32>) {
    camera_pass_rows(
        scene,
        s,
        (camera_iteration, iteration),
        ld_rows,
        0..s.height,
    )
}

/// [`camera_pass`] with visible points for the rows `point_rows` only
/// (the divided camera pass: a worker traces its own rows, and receives
/// the others'); rows in neither range are skipped. A point is the same
/// whichever rows are traced with it.
pub fn camera_pass_rows(
    scene: &Scene,
    s: &IterationSettings,
    (camera_iteration, iteration): (u64, u64),
    ld_rows: std::ops::Range<u32>,
    point_rows: std::ops::Range<u32>,
) -> (Vec<VisiblePoint>, Vec<f32>) {
    camera_pass_masked(
        scene,
        s,
        (camera_iteration, iteration),
        ld_rows,
        point_rows,
        None,
    )
}

/// [`camera_pass_rows`] with the rays each pixel of `ld_rows` averages its
/// chain over given (`delta`, [`chain_paths`] row-major from
/// `ld_rows.start`, as [`super::DeltaPixels::of`] keeps it for a render)
/// rather than traced again; `None` traces them. The same points and Ld
/// either way.
pub fn camera_pass_masked(
    scene: &Scene,
    s: &IterationSettings,
    (camera_iteration, iteration): (u64, u64),
    ld_rows: std::ops::Range<u32>,
    point_rows: std::ops::Range<u32>,
    delta: Option<&[u16]>,
) -> (Vec<VisiblePoint>, Vec<f32>) {
    // Only a scene with a mirror, glass or a light has pixels to give more
    // rays.
    let split = super::delta_pixels::splits(scene, s);
    let delta = delta.filter(|m| m.len() == ld_rows.len() * s.width as usize);
    let rows: Vec<(Vec<VisiblePoint>, Vec<f32>)> = (0..s.height)
        .into_par_iter()
        .map(|y| {
            let want_ld = ld_rows.contains(&y);
            let want_points = point_rows.contains(&y);
            if !want_ld && !want_points {
                return (Vec::new(), Vec::new());
            }
            let mut vps = Vec::with_capacity(s.width as usize * s.eye_points as usize);
            let mut ld = Vec::with_capacity(if want_ld { s.width as usize * 3 } else { 0 });
            for x in 0..s.width {
                let pixel = y * s.width + x;
                let iterations = (camera_iteration, iteration);
                let wants = (want_ld, want_points);
                let paths = || match delta {
                    Some(m) => {
                        m[(y - ld_rows.start) as usize * s.width as usize + x as usize] as u32
                    }
                    None if split => chain_paths(scene, s, pixel),
                    None => 1,
                };
                let l = pixel_rays(scene, s, iterations, pixel, wants, paths, &mut vps);
                if want_ld {
                    ld.extend_from_slice(&l.to_array());
                }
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
