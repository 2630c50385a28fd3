//! Visible points: where a camera path, followed through delta and glossy
//! vertices, meets its first diffuse surface. SPPM and PPM store one per
//! pixel and iteration; classic photon mapping queries its maps there.
//!
//! Step 2 of an SPPM/PPM iteration: a camera path to its visible point (docs/design.md, "The iteration, step by step").

use crate::bsdf::Bsdf;
use crate::integrators::differential::{Differential, footprint_radius};
use crate::integrators::{CameraPath, next_event, shading_normal};
use crate::sampling::Sampler;
use crate::sampling::{Frame, Stream};
use crate::scene::Scene;
use glam::Vec3;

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
    /// Radius of the disk as large as the region's footprint here, from
    /// the camera ray's differential; 0 where it is not known.
    pub footprint: f32,
}

impl VisiblePoint {
    /// `beta * f` for a BSDF whose value does not depend on the directions
    /// (Lambert) and a `wo` above its surface: what a photon arriving from
    /// above deposits per unit of its flux. `None` for other BSDFs, and
    /// where a shading normal is the frame ([`VisiblePoint::photon_weight`]
    /// then weighs each photon).
    #[inline]
    pub fn diffuse_weight(&self) -> Option<Vec3> {
        if self.n != self.ng && self.n != -self.ng {
            return None;
        }
        match &self.bsdf {
            Bsdf::Lambert(l) if self.n.dot(self.wo) > 0.0 => {
                Some(self.beta * (l.albedo * std::f32::consts::FRAC_1_PI))
            }
            Bsdf::Lambert(_) => Some(Vec3::ZERO),
            _ => None,
        }
    }
}

impl VisiblePoint {
    /// What a photon arriving from `wi` (world, towards where it came from)
    /// deposits per unit of its flux: `beta f(wo, wi)`, times |wi.ns| /
    /// `cos_g` where the frame is a shading normal, `cos_g` being |wi.ng|
    /// at the photon's own landing. A photon's flux is per unit of the
    /// geometric area it landed on, so their density measures the integral
    /// of Li |wi.ng| there, where the camera's side of the equation (the
    /// path tracer's) integrates Li |wi.ns|. (The landing's facet, not the
    /// point's: a disk reaches over facet edges, and the point's own |wi.ng|
    /// goes to zero where a neighbour facet's does not, a bias of +0.5% in
    /// a furnace of smooth normals, with a heavy tail.)
    #[inline]
    pub fn photon_weight(&self, wi: Vec3, cos_g: f32) -> Vec3 {
        let f = Frame::new(self.n);
        let v = self.beta * self.bsdf.eval(f.to_local(self.wo), f.to_local(wi));
        if self.n == self.ng || self.n == -self.ng {
            v
        } else if cos_g > 0.0 {
            v * (wi.dot(self.n).abs() / cos_g)
        } else {
            Vec3::ZERO
        }
    }
}

/// Follows a camera ray from `o` along `d` through delta and glossy
/// vertices to the first diffuse one (or a glossy one where `max_depth`
/// ends the path); returns the direct light gathered on the way and the
/// visible point. `rng` scatters the path, `light_rng` samples the lights;
/// without it no direct light is gathered (zero), and the visible point is
/// the same, since the path never draws from `light_rng`. `diff`, the
/// camera ray's differential, follows the path through delta vertices and
/// gives the visible point its footprint.
#[allow(clippy::too_many_arguments)]
pub fn follow_to_diffuse<L: Sampler>(
    scene: &Scene,
    o: Vec3,
    d: Vec3,
    max_depth: u32,
    rng: &mut Stream,
    light_rng: Option<&mut L>,
    pixel: u32,
    diff: Option<Differential>,
) -> (Vec3, Option<VisiblePoint>) {
    let t = follow_to_diffuse_parts(scene, o, d, max_depth, rng, light_rng, pixel, diff);
    (t.ld, t.vp)
}

/// What [`follow_to_diffuse_parts`] found.
#[derive(Clone, Copy, Debug)]
pub struct Traced {
    /// The direct light gathered along the path.
    pub ld: Vec3,
    /// The part of `ld` that is emission met before the first non-delta
    /// vertex (seen straight or through mirrors and glass): what
    /// [`delta_chain_emission`] estimates.
    pub chain: Vec3,
    pub vp: Option<VisiblePoint>,
}

/// [`follow_to_diffuse`], with its Ld's delta-chain part apart.
#[allow(clippy::too_many_arguments)]
pub fn follow_to_diffuse_parts<L: Sampler>(
    scene: &Scene,
    o: Vec3,
    d: Vec3,
    max_depth: u32,
    rng: &mut Stream,
    mut light_rng: Option<&mut L>,
    pixel: u32,
    mut diff: Option<Differential>,
) -> Traced {
    let mut ld = Vec3::ZERO;
    let mut chain = Vec3::ZERO;
    let mut in_chain = true;
    let mut path = CameraPath::new(o, d);
    while let Some(hit) = scene.intersect(path.o, path.d, f32::INFINITY) {
        path.beta *= scene.transmittance(&hit, path.d);
        let sp = scene.surface(&hit);
        let mat = scene.material_of(hit.tri);
        let wo_world = -path.d;
        let edges = diff.as_mut().and_then(|a| a.at_hit(sp.p, sp.ng));

        // Emission seen along the path, MIS-weighted like the path tracer.
        if light_rng.is_some() {
            let le = path.emitted(scene, &sp);
            ld += le;
            if in_chain {
                chain += le;
            }
        }
        let bsdf = mat.bsdf(&scene.textures, sp.uv);
        let Some(n) = shading_normal(&bsdf, &sp, wo_world, mat.double_sided) else {
            break;
        };
        let frame = Frame::new(n);
        let wo = frame.to_local(wo_world);
        let last = max_depth_reached(max_depth, path.depth + 1);

        // A diffuse vertex (or a glossy one where the depth budget ends)
        // becomes the visible point; its direct light is NEE alone, since
        // the path stops and cannot hit the light by BSDF sampling.
        if !bsdf.is_delta() && (!bsdf.is_glossy() || last) {
            if let Some(l) = light_rng.as_deref_mut() {
                ld += path.beta * next_event(scene, &sp, &frame, wo, &bsdf, l, false, true);
            }
            let vp = VisiblePoint {
                p: sp.p,
                n,
                wo: wo_world,
                bsdf,
                ng: sp.ng,
                offset: sp.offset,
                beta: path.beta,
                pixel,
                footprint: edges.map_or(0.0, |(dx, dy)| footprint_radius(dx, dy)),
            };
            return Traced {
                ld,
                chain,
                vp: Some(vp),
            };
        }
        if !bsdf.is_delta()
            && let Some(l) = light_rng.as_deref_mut()
        {
            ld += path.beta * next_event(scene, &sp, &frame, wo, &bsdf, l, true, true);
        }
        let d_in = path.d;
        in_chain &= bsdf.is_delta();
        if last || !path.scatter(&bsdf, &frame, wo, &sp, rng) {
            break;
        }
        // The footprint follows delta bounces only.
        diff = match (edges, diff) {
            (Some(_), Some(mut a)) if path.specular => {
                a.scatter(&bsdf, sp.ns, d_in, path.d).map(|()| a)
            }
            _ => None,
        };
    }
    Traced {
        ld,
        chain,
        vp: None,
    }
}

/// The emission a camera ray from `o` along `d` meets before its first
/// non-delta vertex: [`Traced::chain`] of a path traced the same way, for
/// the price of the delta chain alone (no visible point, no light
/// samples). `rng` draws what the full path would (the lobe, direction and
/// roulette of each delta vertex), so both have one distribution.
pub fn delta_chain_emission(
    scene: &Scene,
    o: Vec3,
    d: Vec3,
    max_depth: u32,
    rng: &mut Stream,
) -> Vec3 {
    let mut le = Vec3::ZERO;
    let mut path = CameraPath::new(o, d);
    while let Some(hit) = scene.intersect(path.o, path.d, f32::INFINITY) {
        path.beta *= scene.transmittance(&hit, path.d);
        let sp = scene.surface(&hit);
        let mat = scene.material_of(hit.tri);
        le += path.emitted(scene, &sp);
        let bsdf = mat.bsdf(&scene.textures, sp.uv);
        let wo_world = -path.d;
        if !bsdf.is_delta() || max_depth_reached(max_depth, path.depth + 1) {
            break;
        }
        let Some(n) = shading_normal(&bsdf, &sp, wo_world, mat.double_sided) else {
            break;
        };
        let frame = Frame::new(n);
        if !path.scatter(&bsdf, &frame, frame.to_local(wo_world), &sp, rng) {
            break;
        }
    }
    le
}

#[inline]
fn max_depth_reached(max_depth: u32, depth: u32) -> bool {
    max_depth > 0 && depth >= max_depth
}
