//! Rendering a tile with the photon maps (Jensen 2001, sec. 9.1): the
//! radiance of a camera sample split into
//!
//! L = Le + L_direct + L_caustic + L_indirect
//!
//! with the camera path followed through specular surfaces to the first
//! diffuse vertex x (as SPPM's camera pass does), Le and L_direct there
//! by next-event estimation, L_caustic from the caustic map at x, and
//! L_indirect by final gathering (through the irradiance cache at
//! Lambertian points when there is one), or from the indirect photons of
//! the global map at x with direct visualisation.

use super::cache::RecordSet;
use super::gather::final_gather;
use super::map::Query;
use super::{Maps, PmSettings, Term};
use crate::bsdf::Bsdf;
use crate::integrators::visible::{VisiblePoint, follow_to_diffuse};
use crate::integrators::{Tile, camera_ray};
use crate::sampling::{Purpose, Stream};
use crate::scene::Scene;
use glam::Vec3;
use std::f32::consts::FRAC_1_PI;

/// L_indirect at `vp` (towards its camera path, before its throughput).
fn indirect(
    scene: &Scene,
    maps: &Maps,
    cache: Option<&RecordSet>,
    s: &PmSettings,
    vp: &VisiblePoint,
    rng: &mut Stream,
) -> Vec3 {
    if s.direct {
        return match &maps.indirect {
            Some(m) => m.radiance(&query(scene, vp), s.k as usize, s.max_radius * s.max_radius),
            None => Vec3::ZERO,
        };
    }
    if let (Some(cache), Bsdf::Lambert(b)) = (cache, &vp.bsdf)
        && let Some(e) = cache.irradiance(vp.p, vp.n)
    {
        return b.albedo * FRAC_1_PI * e;
    }
    final_gather(scene, maps, s, vp, rng)
}

fn query<'a>(scene: &Scene, vp: &'a VisiblePoint) -> Query<'a> {
    Query {
        p: vp.p,
        n: vp.n,
        shaded: !scene.tri_ns.is_empty(),
        wo: vp.wo,
        bsdf: &vp.bsdf,
    }
}

/// One camera sample of pixel (px, py).
pub fn pixel_sample(
    scene: &Scene,
    maps: &Maps,
    cache: Option<&RecordSet>,
    s: &PmSettings,
    px: u32,
    py: u32,
    sample: u32,
) -> Vec3 {
    let pixel = py * s.camera.width + px;
    let mut rng = Stream::new(
        s.camera.seed,
        Purpose::PmCamera,
        pixel as u64,
        sample as u64,
    );
    let mut light = Stream::new(s.camera.seed, Purpose::PmLight, pixel as u64, sample as u64);
    let (o, d) = camera_ray(
        scene,
        &s.camera.lens,
        (s.camera.width, s.camera.height),
        (px, py),
        &mut rng,
    );
    let (ld, vp) = follow_to_diffuse(
        scene,
        o,
        d,
        s.camera.max_depth,
        &mut rng,
        Some(&mut light),
        pixel,
        None,
    );
    let Some(vp) = vp else {
        return if matches!(s.term, Term::All | Term::Direct) {
            ld
        } else {
            Vec3::ZERO
        };
    };
    let r2 = s.max_radius * s.max_radius;
    let caustic = || vp.beta * maps.caustic.radiance(&query(scene, &vp), s.k as usize, r2);
    let mut gather_rng = Stream::new(
        s.camera.seed,
        Purpose::PmGather,
        pixel as u64,
        sample as u64,
    );
    let mut rest = || vp.beta * indirect(scene, maps, cache, s, &vp, &mut gather_rng);
    match s.term {
        Term::All => ld + caustic() + rest(),
        Term::Direct => ld,
        Term::Caustic => caustic(),
        Term::Indirect => rest(),
    }
}

/// Renders a tile: row-major RGB, and the count of samples whose value
/// was not finite (dropped).
pub fn render_tile(
    scene: &Scene,
    maps: &Maps,
    cache: Option<&RecordSet>,
    s: &PmSettings,
    tile: Tile,
) -> (Vec<f32>, u64) {
    let never = std::sync::atomic::AtomicBool::new(false);
    render_tile_until(scene, maps, cache, s, tile, &never).expect("never cancelled")
}

/// [`render_tile`], or `None` once `cancel` is raised.
pub fn render_tile_until(
    scene: &Scene,
    maps: &Maps,
    cache: Option<&RecordSet>,
    s: &PmSettings,
    tile: Tile,
    cancel: &std::sync::atomic::AtomicBool,
) -> Option<(Vec<f32>, u64)> {
    crate::integrators::render_tile_with(tile, s.camera.spp, cancel, |px, py, k| {
        pixel_sample(scene, maps, cache, s, px, py, k)
    })
}
