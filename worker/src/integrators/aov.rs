//! The guides a denoiser takes (`sppm render --aovs`): per pixel the
//! albedo and the shading normal at the first non-specular vertex, followed
//! through mirrors and glass as SPPM's visible points are
//! ([`super::visible::follow_to_diffuse`]), and the depth of the first hit
//! along the camera's view axis. OpenImageDenoise asks for exactly these:
//! "for perfect specular materials the albedo [and normal] of the next
//! hit", the albedo times the tint of the mirrors and glass on the way
//! (here the path's throughput, which also carries a volume's absorption).
//!
//! Each sample draws from `(seed, Aov, pixel, sample)`, so a pixel's guides
//! are the same bits for any tiling and any worker, like the image.

use super::Tile;
use super::pt::PtSettings;
use super::visible::follow_to_diffuse;
use crate::bsdf::Bsdf;
use crate::sampling::{Purpose, Stream};
use crate::scene::Scene;
use glam::Vec3;
use std::sync::atomic::AtomicBool;

/// Floats a pixel on the wire: albedo RGB, normal XYZ, depth.
pub const CHANNELS: usize = 7;

/// The depth where no sample of a pixel met a surface: Blender's value for
/// "no surface" in its Z pass.
pub const NO_DEPTH: f32 = 1e10;

/// What a BSDF reflects of white light, as a denoiser's albedo: a diffuse
/// surface's colour, a PBR surface's base colour (the metal's tint or the
/// dielectric's diffuse colour), a mirror's colour; glass, which the path
/// looks through, white.
pub fn albedo(bsdf: &Bsdf) -> Vec3 {
    match bsdf {
        Bsdf::Lambert(l) => l.albedo,
        Bsdf::Pbr(p) => p.base,
        Bsdf::Mirror(m) => m.color,
        Bsdf::Dielectric(_) => Vec3::ONE,
    }
}

/// One camera sample of pixel (px, py): albedo, normal, depth (0 for a
/// miss) and whether it met a surface (1 or 0), 8 numbers whose means
/// [`finish`] turns into the pixel's guides.
pub fn pixel_sample(scene: &Scene, s: &PtSettings, px: u32, py: u32, sample: u32) -> [f32; 8] {
    let pixel = py as u64 * s.width as u64 + px as u64;
    let mut rng = Stream::new(s.seed, Purpose::Aov, pixel, sample as u64);
    let (o, d) = super::camera_ray(scene, &s.lens, (s.width, s.height), (px, py), &mut rng);
    let Some(first) = scene.intersect(o, d, f32::INFINITY) else {
        return [0.0; 8];
    };
    let cam = &scene.camera;
    let forward = cam.rotation * Vec3::NEG_Z;
    let depth = (o + d * first.t - cam.position).dot(forward);
    let (_, vp) =
        follow_to_diffuse::<Stream>(scene, o, d, s.max_depth, &mut rng, None, pixel as u32, None);
    let (a, n) = vp.map_or((Vec3::ZERO, Vec3::ZERO), |vp| {
        (vp.beta * albedo(&vp.bsdf), vp.n)
    });
    [a.x, a.y, a.z, n.x, n.y, n.z, depth, 1.0]
}

/// A pixel's guides from the means of its samples: the depth is the mean
/// over the samples that hit, [`NO_DEPTH`] where none did.
pub fn finish(mean: [f32; 8]) -> [f32; CHANNELS] {
    let depth = if mean[7] > 0.0 {
        mean[6] / mean[7]
    } else {
        NO_DEPTH
    };
    let [a0, a1, a2, n0, n1, n2, ..] = mean;
    [a0, a1, a2, n0, n1, n2, depth]
}

/// Renders a tile's guides, [`CHANNELS`] floats a pixel, or `None` once
/// `cancel` is raised; and the samples dropped as non-finite.
pub fn render_tile_until(
    scene: &Scene,
    s: &PtSettings,
    tile: Tile,
    cancel: &AtomicBool,
) -> Option<(Vec<f32>, u64)> {
    let (means, dropped) = super::render_tile_channels(tile, s.spp, cancel, |px, py, k| {
        pixel_sample(scene, s, px, py, k)
    })?;
    let out = means
        .chunks_exact(8)
        .flat_map(|m| finish(m.try_into().expect("8 channels")))
        .collect();
    Some((out, dropped))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_is_the_mean_over_hits_and_a_miss_is_no_surface() {
        let g = finish([0.5, 0.25, 0.0, 0.0, 1.0, 0.0, 1.5, 0.5]);
        assert_eq!(g, [0.5, 0.25, 0.0, 0.0, 1.0, 0.0, 3.0]);
        assert_eq!(finish([0.0; 8])[6], NO_DEPTH);
    }
}
