//! The last step of loading: what the nodes gave, made a scene (normals,
//! lights, the BVH, the camera's focus), and the warnings a scene with
//! nothing to render gets.

use super::{Builder, SceneError};
use crate::scene::Scene;
use glam::{Vec2, Vec3};

impl Builder<'_> {
    /// Normals, lights, the BVH; the camera check.
    pub(super) fn finish(mut self) -> Result<Scene, SceneError> {
        let mut camera = self
            .camera
            .ok_or_else(|| self.scene_error("it has no perspective camera"))?;
        if self.degenerate > 0 {
            self.warn(format!(
                "{} zero-area triangles were dropped",
                self.degenerate
            ));
        }
        if self.tris.is_empty() {
            return Err(self.no_triangles());
        }
        if !self.tri_tangents.is_empty() {
            self.tri_tangents
                .resize(self.tris.len(), [glam::Vec4::ZERO; 3]);
        }
        for uv in self.tri_uv.iter_mut().filter(|uv| !uv.is_empty()) {
            uv.resize(self.tris.len(), [Vec2::ZERO; 3]);
        }
        if !self.tri_ns.is_empty() {
            // The triangles after the last with normals have none.
            self.tri_ns.resize(self.tris.len(), [Vec3::ZERO; 3]);
        }
        let punctual = std::mem::take(&mut self.punctual);
        let d = crate::scene::pose::derive(
            &self.tris,
            &self.tri_material,
            &self.materials,
            punctual,
            camera.position,
        );
        let bounds = d.bounds;
        self.check_size(bounds)?;
        self.check_power(&d.lights, 0.5 * (bounds.1 - bounds.0).length())?;
        if camera.focus_distance <= 0.0 {
            // No focus distance given: the scene's centre, along the view axis.
            let axis = camera.rotation * -Vec3::Z;
            let centre = 0.5 * (bounds.0 + bounds.1);
            camera.focus_distance = (centre - camera.position)
                .dot(axis)
                .max(1e-6 * (1.0 + camera.position.abs().max_element()));
            if camera.aperture_radius > 0.0 {
                self.warn(format!(
                    "the camera has an aperture but no focus_distance: focusing at {} m",
                    camera.focus_distance
                ));
            }
        }
        let lights = d.lights;
        if lights.is_empty() {
            self.warn("the scene has no light: the image will be black".into());
        }
        let animation = self
            .animated
            .take()
            .filter(|a| !a.channels.is_empty())
            .map(std::sync::Arc::new);
        let scene = Scene {
            name: self.file,
            normals: d.normals,
            accel: d.accel,
            tris: self.tris,
            tri_material: self.tri_material,
            tri_uv: self.tri_uv,
            tri_ns: self.tri_ns,
            tri_tangents: self.tri_tangents,
            cutouts: self
                .materials
                .iter()
                .any(|m| m.alpha != crate::scene::material::Alpha::Opaque),
            absorbing: self.materials.iter().any(|m| m.absorption != Vec3::ZERO),
            materials: self.materials,
            textures: std::sync::Arc::new(self.textures),
            lights,
            camera,
            bounds,
            warnings: self.warnings,
            animation,
        };
        // Section 6b: without a shutter the scene is seen at time 0, which an
        // animation may move away from the rest pose.
        Ok(match &scene.animation {
            Some(a) => scene.posed(&a.clone(), 0.0),
            None => scene,
        })
    }
}
