//! What follows from the triangles (normals, bounds, light table, BVH),
//! shared by loading and by posing an animated scene at a shutter time.

use super::animation::Animated;
use super::light::{Lights, Punctual};
use super::{Material, Scene};
use crate::geometry::Accel;
use glam::{Mat3, Vec3};
use std::sync::Arc;

/// The state derived from world-space triangles.
pub(crate) struct Derived {
    pub normals: Vec<Vec3>,
    pub bounds: (Vec3, Vec3),
    pub lights: Lights,
    pub accel: Accel,
}

pub(crate) fn derive(
    tris: &[[Vec3; 3]],
    tri_material: &[u32],
    materials: &[Material],
    punctual: Vec<Punctual>,
    fallback: Vec3,
) -> Derived {
    let normals: Vec<Vec3> = tris
        .iter()
        .map(|t| (t[1] - t[0]).cross(t[2] - t[0]).normalize_or_zero())
        .collect();
    let mut bounds = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for p in tris.iter().flatten() {
        bounds = (bounds.0.min(*p), bounds.1.max(*p));
    }
    if tris.is_empty() {
        bounds = (fallback, fallback);
    }
    let (mut emitters, mut area, mut power) = (Vec::new(), Vec::new(), Vec::new());
    for (i, t) in tris.iter().enumerate() {
        let m = &materials[tri_material[i] as usize];
        if m.is_emissive() {
            let a = 0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length();
            let sides = if m.double_sided { 2.0 } else { 1.0 };
            let lum = m.emission.dot(Vec3::new(0.2126, 0.7152, 0.0722));
            emitters.push(i as u32);
            area.push(a);
            power.push(lum * a * std::f32::consts::PI * sides);
        }
    }
    let radius = 0.5 * (bounds.1 - bounds.0).length();
    Derived {
        lights: Lights::build(emitters, area, power, punctual, tris.len(), radius),
        accel: Accel::build(tris),
        normals,
        bounds,
    }
}

/// The rotation part of a rigid (possibly scaled) transform.
pub(crate) fn rotation_of(m: Mat3) -> Mat3 {
    Mat3::from_cols(
        m.x_axis.normalize_or_zero(),
        m.y_axis.normalize_or_zero(),
        m.z_axis.normalize_or_zero(),
    )
}

impl Scene {
    /// Whether the scene moves (has animation channels).
    pub fn is_animated(&self) -> bool {
        self.animation
            .as_ref()
            .is_some_and(|a| !a.channels.is_empty())
    }

    /// The scene posed at animation time `t` (seconds): triangles, camera and
    /// punctual lights follow their nodes. A static scene is returned as is.
    pub fn at_time(self: &Arc<Scene>, t: f32) -> Arc<Scene> {
        let Some(a) = self.animation.as_ref().filter(|a| !a.channels.is_empty()) else {
            return self.clone();
        };
        Arc::new(self.posed(a, t))
    }

    pub(crate) fn posed(&self, a: &Arc<Animated>, t: f32) -> Scene {
        let world = a.world_matrices(t);
        let mut tris = self.tris.clone();
        for (node, range) in &a.instances {
            let m = world[*node];
            for i in range.clone() {
                tris[i] = a.local_tris[i].map(|p| m.transform_point3(p));
            }
        }
        let mut camera = self.camera;
        if let Some(n) = a.camera_node {
            camera.position = world[n].w_axis.truncate();
            camera.rotation = rotation_of(Mat3::from_mat4(world[n]));
        }
        let punctual = a
            .lights
            .iter()
            .map(|(n, l)| l.transformed(&world[*n]))
            .collect();
        let d = derive(
            &tris,
            &self.tri_material,
            &self.materials,
            punctual,
            camera.position,
        );
        Scene {
            name: self.name.clone(),
            tris,
            normals: d.normals,
            tri_material: self.tri_material.clone(),
            tri_uv: self.tri_uv.clone(),
            tri_ns: self.tri_ns.clone(),
            tri_tangents: self.tri_tangents.clone(),
            materials: self.materials.clone(),
            cutouts: self.cutouts,
            absorbing: self.absorbing,
            textures: self.textures.clone(),
            lights: d.lights,
            camera,
            accel: d.accel,
            bounds: d.bounds,
            warnings: self.warnings.clone(),
            animation: self.animation.clone(),
        }
    }
}
