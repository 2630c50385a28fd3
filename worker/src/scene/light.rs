//! The scene's lights: emissive triangles (area lights) and
//! `KHR_lights_punctual` point, spot and directional lights, chosen in
//! proportion to their power from one table over exactly the lights that
//! exist.

use super::Scene;
use crate::geometry::offset_origin;
use crate::sampling::{
    Distribution1D, Frame, Sampler, cosine_hemisphere, uniform_sphere, uniform_triangle,
};
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

/// A `KHR_lights_punctual` light in world space.
#[derive(Clone, Copy, Debug)]
pub enum Punctual {
    /// Radiant intensity I = colour * intensity (W/sr).
    Point { position: Vec3, intensity: Vec3 },
    /// glTF's smooth falloff: t = saturate(cos * scale + offset), I * t^2.
    Spot {
        position: Vec3,
        /// Unit direction the spot points to.
        direction: Vec3,
        intensity: Vec3,
        scale: f32,
        offset: f32,
        cos_outer: f32,
    },
    /// Irradiance E = colour * intensity on a surface facing it.
    Directional { direction: Vec3, irradiance: Vec3 },
}

/// glTF's smooth spot falloff at `cos` from the axis: saturate(cos * scale
/// + offset)^2 (KHR_lights_punctual's reference implementation).
#[inline]
pub fn spot_falloff(cos: f32, scale: f32, offset: f32) -> f32 {
    let t = (cos * scale + offset).clamp(0.0, 1.0);
    t * t
}

impl Punctual {
    /// The light moved by a node's world matrix (defined at the node's
    /// origin, pointing down its -Z).
    pub fn transformed(&self, m: &glam::Mat4) -> Punctual {
        let pos = |p: Vec3| m.transform_point3(p);
        let dir = |d: Vec3| m.transform_vector3(d).normalize_or_zero();
        match *self {
            Punctual::Point {
                position,
                intensity,
            } => Punctual::Point {
                position: pos(position),
                intensity,
            },
            Punctual::Spot {
                position,
                direction,
                intensity,
                scale,
                offset,
                cos_outer,
            } => Punctual::Spot {
                position: pos(position),
                direction: dir(direction),
                intensity,
                scale,
                offset,
                cos_outer,
            },
            Punctual::Directional {
                direction,
                irradiance,
            } => Punctual::Directional {
                direction: dir(direction),
                irradiance,
            },
        }
    }
}

/// One light sample seen from a shading point.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Unit direction from the shading point towards the light.
    pub wi: Vec3,
    /// Distance to the light point (shadow rays stop short of it).
    pub dist: f32,
    /// Incident radiance times the delta-light factors (intensity / d^2, E),
    /// not yet divided by `pdf`.
    pub li: Vec3,
    /// Probability density of the sample: solid angle for area lights
    /// (including the light choice); the choice probability alone for
    /// delta lights.
    pub pdf: f32,
    pub delta: bool,
    /// Where the shadow ray must end (the light point offset off its triangle).
    pub target: Vec3,
}

#[derive(Clone, Debug, Default)]
pub struct Lights {
    /// Triangle index of each area light.
    pub emitters: Vec<u32>,
    /// Area of each area light.
    pub emitter_area: Vec<f32>,
    pub punctual: Vec<Punctual>,
    /// Over `emitters` then `punctual`, by power; `None` without lights.
    pub choice: Option<Distribution1D>,
    /// For each scene triangle, its index in `emitters` (`u32::MAX` if it
    /// emits nothing); empty when the scene has no area light.
    pub emitter_of_tri: Vec<u32>,
}

fn luminance(c: Vec3) -> f32 {
    c.dot(Vec3::new(0.2126, 0.7152, 0.0722))
}

/// [`luminance`] in f64, for powers: colour x intensity x 4 pi (or x the
/// lit disk's area) can pass f32's 3.4e38 for a colour that f32 holds.
pub(crate) fn luminance64(c: Vec3) -> f64 {
    0.2126 * c.x as f64 + 0.7152 * c.y as f64 + 0.0722 * c.z as f64
}

/// The most a light may give (W, W/sr, W/m^2 or W/m^2/sr, each colour
/// channel and the whole light's power): the sun's intensity is 3e25 W/sr
/// but its irradiance 1.4e3 W/m^2, a bright lamp's radiance 1e7 W/m^2/sr.
/// f32's 3.4e38 then leaves 1e18 for the products the transport forms
/// (flux / pdf, sums over iterations, / pi r^2): a light of 3e38 W/sr gave
/// an infinite power and was dropped as if there were none (issue 45).
pub const MAX_LIGHT: f64 = 1e20;

impl Punctual {
    /// The light's power (W, luminance-weighted), in f64; a directional
    /// light's is what falls on the disk of radius `scene_radius`.
    pub fn power(&self, scene_radius: f32) -> f64 {
        use std::f64::consts::PI;
        match *self {
            Punctual::Point { intensity, .. } => 4.0 * PI * luminance64(intensity),
            Punctual::Spot {
                intensity,
                cos_outer,
                ..
            } => 2.0 * PI * (1.0 - cos_outer as f64) * luminance64(intensity),
            Punctual::Directional { irradiance, .. } => {
                let r = scene_radius as f64;
                PI * r * r * luminance64(irradiance)
            }
        }
    }
}

impl Lights {
    pub fn is_empty(&self) -> bool {
        self.choice.is_none()
    }

    /// Total power of the lights (W, luminance-weighted, as the choice
    /// table weighs them): the scale of one photon's flux.
    pub fn power(&self) -> f64 {
        self.choice.as_ref().map_or(0.0, |c| c.total())
    }

    /// Builds the choice table. `scene_radius` sizes the disk a directional
    /// light shines on, for its power.
    pub fn build(
        emitters: Vec<u32>,
        emitter_area: Vec<f32>,
        emitter_power: Vec<f32>,
        punctual: Vec<Punctual>,
        triangle_count: usize,
        scene_radius: f32,
    ) -> Lights {
        // In f32 as the images have always been made (the bytes of the
        // golden tests); the loader refuses a light whose f64 power
        // ([`Punctual::power`]) passes `MAX_LIGHT`, so these stay finite.
        let mut weights: Vec<f64> = emitter_power.iter().map(|&p| p as f64).collect();
        for l in &punctual {
            weights.push(match *l {
                Punctual::Point { intensity, .. } => 4.0 * PI * luminance(intensity),
                Punctual::Spot {
                    intensity,
                    cos_outer,
                    ..
                } => 2.0 * PI * (1.0 - cos_outer) * luminance(intensity),
                Punctual::Directional { irradiance, .. } => {
                    PI * scene_radius * scene_radius * luminance(irradiance)
                }
            } as f64);
        }
        let mut emitter_of_tri = Vec::new();
        if !emitters.is_empty() {
            emitter_of_tri = vec![u32::MAX; triangle_count];
            for (i, &t) in emitters.iter().enumerate() {
                emitter_of_tri[t as usize] = i as u32;
            }
        }
        Lights {
            choice: Distribution1D::new(&weights),
            emitters,
            emitter_area,
            punctual,
            emitter_of_tri,
        }
    }

    /// Samples a light for the shading point `p` (offset origin `o`) with
    /// one number for the choice and two for the point on it.
    pub fn sample(&self, scene: &Scene, p: Vec3, uc: f32, u: Vec2) -> Option<LightSample> {
        let choice = self.choice.as_ref()?;
        let (i, p_choice) = choice.sample(uc);
        if p_choice <= 0.0 {
            return None;
        }
        if i < self.emitters.len() {
            let tri = self.emitters[i];
            let t = &scene.tris[tri as usize];
            let b = uniform_triangle(u);
            let q = t[0] * (1.0 - b.x - b.y) + t[1] * b.x + t[2] * b.y;
            let ng = scene.normals[tri as usize];
            let to = q - p;
            let d2 = to.length_squared();
            if !(d2 > 0.0) {
                return None;
            }
            let dist = d2.sqrt();
            let wi = to / dist;
            let cos_l = -wi.dot(ng);
            let front = cos_l > 0.0;
            let m = scene.material_of(tri);
            let uv = scene.uv_at(tri, b.x, b.y);
            let le = m.emitted(&scene.textures, uv, front);
            if cos_l == 0.0 || le == Vec3::ZERO {
                return None;
            }
            let pdf = p_choice * d2 / (self.emitter_area[i] * cos_l.abs());
            let target = offset_origin(q, ng, -wi, crate::geometry::offset_scale(q, t));
            return Some(LightSample {
                wi,
                dist,
                li: le,
                pdf,
                delta: false,
                target,
            });
        }
        match self.punctual[i - self.emitters.len()] {
            Punctual::Point {
                position,
                intensity,
            } => {
                let to = position - p;
                let d2 = to.length_squared();
                let dist = d2.sqrt();
                (d2 > 0.0).then(|| LightSample {
                    wi: to / dist,
                    dist,
                    li: intensity / d2,
                    pdf: p_choice,
                    delta: true,
                    target: position,
                })
            }
            Punctual::Spot {
                position,
                direction,
                intensity,
                scale,
                offset,
                ..
            } => {
                let to = position - p;
                let d2 = to.length_squared();
                let dist = d2.sqrt();
                if !(d2 > 0.0) {
                    return None;
                }
                let wi = to / dist;
                let falloff = spot_falloff((-wi).dot(direction), scale, offset);
                (falloff > 0.0).then(|| LightSample {
                    wi,
                    dist,
                    li: intensity * falloff / d2,
                    pdf: p_choice,
                    delta: true,
                    target: position,
                })
            }
            Punctual::Directional {
                direction,
                irradiance,
            } => {
                let wi = -direction;
                let dist = 4.0 * scene.radius() + (p - scene.centre()).length();
                Some(LightSample {
                    wi,
                    dist,
                    li: irradiance,
                    pdf: p_choice,
                    delta: true,
                    target: p + wi * dist,
                })
            }
        }
    }

    /// Solid-angle density with which [`Lights::sample`] would have chosen
    /// the point `q` of emissive triangle `tri` from `p` (for MIS).
    pub fn pdf_area(&self, scene: &Scene, tri: u32, p: Vec3, q: Vec3) -> f32 {
        let Some(choice) = &self.choice else {
            return 0.0;
        };
        let Some(&e) = self.emitter_of_tri.get(tri as usize) else {
            return 0.0;
        };
        if e == u32::MAX {
            return 0.0;
        }
        let to = q - p;
        let d2 = to.length_squared();
        let cos_l = (to.normalize_or_zero())
            .dot(scene.normals[tri as usize])
            .abs();
        if cos_l == 0.0 {
            return 0.0;
        }
        choice.pmf(e as usize) * d2 / (self.emitter_area[e as usize] * cos_l)
    }
}

/// Samples photon `k`'s origin, direction and flux (the power estimate of
/// one sample: Le cos / (p_light p_pos p_dir)).
pub fn emit(scene: &Scene, rng: &mut impl Sampler) -> Option<(Vec3, Vec3, Vec3, Vec3)> {
    let lights = &scene.lights;
    let choice = lights.choice.as_ref()?;
    let (i, p_choice) = choice.sample(rng.next_f32());
    let (u_pos, u_dir) = (rng.next_2d(), rng.next_2d());
    let u_side = rng.next_f32();
    if i < lights.emitters.len() {
        let tri = lights.emitters[i];
        let t = &scene.tris[tri as usize];
        let b = uniform_triangle(u_pos);
        let p = t[0] * (1.0 - b.x - b.y) + t[1] * b.x + t[2] * b.y;
        let mat = scene.material_of(tri);
        let mut ng = scene.normals[tri as usize];
        let mut sides = 1.0;
        if mat.double_sided {
            sides = 2.0;
            if u_side < 0.5 {
                ng = -ng;
            }
        }
        let uv = scene.uv_at(tri, b.x, b.y);
        let le = mat.emitted(&scene.textures, uv, true);
        // Cosine-weighted: Le cos / (p_choice / A * cos / pi / sides).
        let d = Frame::new(ng).to_world(cosine_hemisphere(u_dir));
        let flux = le * (PI * lights.emitter_area[i] * sides / p_choice);
        let o = offset_origin(p, ng, d, crate::geometry::offset_scale(p, t));
        return Some((o, d, flux, ng));
    }
    match lights.punctual[i - lights.emitters.len()] {
        Punctual::Point {
            position,
            intensity,
        } => {
            let d = uniform_sphere(u_dir);
            Some((position, d, intensity * (4.0 * PI / p_choice), d))
        }
        Punctual::Spot {
            position,
            direction,
            intensity,
            scale,
            offset,
            cos_outer,
        } => {
            // Uniform in the outer cone: pdf = 1 / (2 pi (1 - cos_outer)).
            let cos = 1.0 - u_dir.x * (1.0 - cos_outer);
            let sin = (1.0 - cos * cos).max(0.0).sqrt();
            let phi = 2.0 * PI * u_dir.y;
            let d =
                Frame::new(direction).to_world(Vec3::new(sin * phi.cos(), sin * phi.sin(), cos));
            let falloff = spot_falloff(cos, scale, offset);
            let flux = intensity * (falloff * 2.0 * PI * (1.0 - cos_outer) / p_choice);
            (falloff > 0.0).then_some((position, d, flux, d))
        }
        Punctual::Directional {
            direction,
            irradiance,
        } => {
            // A disk of the scene's bounding radius, across the beam.
            let r = scene.radius();
            let disk = crate::sampling::concentric_disk(u_pos) * r;
            let f = Frame::new(direction);
            let o = scene.centre() - direction * (2.0 * r) + f.s * disk.x + f.t * disk.y;
            Some((
                o,
                direction,
                irradiance * (PI * r * r / p_choice),
                direction,
            ))
        }
    }
}
