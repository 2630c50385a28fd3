//! The reference path tracer: unidirectional paths from the camera with
//! next-event estimation for every light, multiple importance sampling
//! (power heuristic) between light and BSDF sampling for area lights,
//! punctual lights by next-event estimation only, Russian roulette for
//! unbounded depth. Our ground truth where no reference exists.

use super::{CameraPath, Tile, next_event, shading_normal};
use crate::sampling::{Frame, Purpose, Stream};
use crate::scene::Scene;
use glam::Vec3;

/// Settings with their defaults.
#[derive(Clone, Copy, Debug)]
pub struct PtSettings {
    pub width: u32,
    pub height: u32,
    /// Samples per pixel.
    pub spp: u32,
    pub seed: u64,
    /// Largest number of scattering events; 0 = unbounded.
    pub max_depth: u32,
    /// Command-line lens overrides.
    pub lens: crate::scene::camera::Lens,
}

impl Default for PtSettings {
    fn default() -> Self {
        PtSettings {
            width: 512,
            height: 512,
            spp: 64,
            seed: 0,
            max_depth: 0,
            lens: Default::default(),
        }
    }
}

/// The light this path tracer cannot find in `scene`, as a sentence, or
/// `None`. A punctual light (point, spot, directional) is reached only by
/// next-event estimation, and a mirror or smooth glass takes none: a path
/// whose light comes from a punctual light by way of such a surface (a
/// caustic, a sun through a glass pane) has zero probability here, so pt
/// converges to an image without it. The photon integrators trace those
/// paths from the light.
pub fn blind_spot(scene: &Scene) -> Option<String> {
    let punctual = scene.lights.punctual.len();
    let mut delta: Vec<usize> = scene
        .tri_material
        .iter()
        .map(|&m| m as usize)
        .filter(|&m| scene.materials[m].kind.is_delta())
        .collect();
    delta.sort_unstable();
    delta.dedup();
    if punctual == 0 || delta.is_empty() {
        return None;
    }
    Some(format!(
        "pt cannot find the light that goes from a punctual light ({punctual} here) by way of a \
         mirror or smooth glass ({} such materials here) to a surface, as a caustic or a sun \
         through a glass pane does: no path it samples carries that light, so its image lacks it \
         however many samples it takes; sppm, ppm and pm trace it from the light",
        delta.len(),
    ))
}

/// Radiance arriving at `o` from direction `-d`, one sample.
pub fn radiance(scene: &Scene, o: Vec3, d: Vec3, rng: &mut Stream, max_depth: u32) -> Vec3 {
    let mut l = Vec3::ZERO;
    let mut path = CameraPath::new(o, d);
    // Until the first diffuse vertex, where SPPM's visible point would be.
    let mut camera_side = true;
    // A ray that leaves the scene ends the path: there is no environment.
    while let Some(hit) = scene.intersect(path.o, path.d, f32::INFINITY) {
        path.beta *= scene.transmittance(&hit, path.d);
        let sp = scene.surface(&hit);
        let mat = scene.material_of(hit.tri);
        let wo_world = -path.d;

        // Emission, MIS-weighted against next-event estimation.
        l += path.emitted(scene, &sp);
        if max_depth > 0 && path.depth >= max_depth {
            break;
        }

        let bsdf = mat.bsdf(&scene.textures, sp.uv);
        let Some(n) = shading_normal(&bsdf, &sp, wo_world, mat.double_sided) else {
            break;
        };
        let frame = Frame::new(n);
        let wo = frame.to_local(wo_world);

        // Next-event estimation.
        if !bsdf.is_delta() {
            l += path.beta * next_event(scene, &sp, &frame, wo, &bsdf, rng, true, camera_side);
            camera_side &= bsdf.is_glossy();
        } else {
            rng.next_f32();
            rng.next_2d();
        }

        // Continue by sampling the BSDF; Russian roulette keeps the
        // throughput's largest channel at 1.
        if !path.scatter(&bsdf, &frame, wo, &sp, rng) {
            break;
        }
    }
    l
}

/// One camera sample of pixel (px, py): box-filtered jitter over the pixel square.
#[inline]
pub fn pixel_sample(scene: &Scene, s: &PtSettings, px: u32, py: u32, sample: u32) -> Vec3 {
    let pixel = py as u64 * s.width as u64 + px as u64;
    let mut rng = Stream::new(s.seed, Purpose::PathTracer, pixel, sample as u64);
    let (o, d) = super::camera_ray(scene, &s.lens, (s.width, s.height), (px, py), &mut rng);
    radiance(scene, o, d, &mut rng, s.max_depth)
}

/// Renders a tile: row-major RGB radiance, and the count of samples whose
/// value was not finite (dropped, so that one bad path cannot poison the image).
pub fn render_tile(scene: &Scene, s: &PtSettings, tile: Tile) -> (Vec<f32>, u64) {
    let never = std::sync::atomic::AtomicBool::new(false);
    render_tile_until(scene, s, tile, &never).expect("never cancelled")
}

/// [`render_tile`], or `None` once `cancel` is raised.
pub fn render_tile_until(
    scene: &Scene,
    s: &PtSettings,
    tile: Tile,
    cancel: &std::sync::atomic::AtomicBool,
) -> Option<(Vec<f32>, u64)> {
    super::render_tile_with(tile, s.spp, cancel, |px, py, k| {
        pixel_sample(scene, s, px, py, k)
    })
}

#[cfg(test)]
pub(crate) mod tests;
