//! What f32 can carry (docs/scene-conventions.md, sections 3 and 6): a
//! scene too small, too large or too far from the origin for f32 to
//! resolve, a scene with nothing to render, and a light whose power f32
//! cannot hold through the transport, are refused at load, naming what is
//! wrong with the file. Before this they reached the coordinator as a
//! worker's odd answer ("scene_diameter 0"), or as "the scene has no
//! light" for a light of 3e38 W/sr (issue 45).

use super::{Builder, SceneError};
use crate::scene::light::{Lights, MAX_LIGHT, luminance64};
use glam::Vec3;
use std::collections::BTreeMap;

/// The smallest scene (m across): the radii start at a small share of the
/// diameter and their squares must stay normal f32 numbers (1.2e-38).
pub const MIN_DIAMETER: f64 = 1e-12;
/// The largest scene (m across): areas and squared radii must stay finite.
pub const MAX_DIAMETER: f64 = 1e15;
/// The scene's diameter over its distance from the origin, at least: with
/// less, f32 has fewer than 8 steps across the whole scene (its step is
/// 2^-23 of the distance).
pub const MIN_RELATIVE_DIAMETER: f64 = 1.0 / 1_048_576.0;

/// `Err(why)` unless each channel of `c` (what the file gave, multiplied
/// in f64) is finite, non-negative and at most [`MAX_LIGHT`].
pub(super) fn check_light_value(c: [f64; 3], unit: &str) -> Result<(), String> {
    if c.iter().any(|v| !v.is_finite() || *v < 0.0) {
        return Err(format!(
            "its colour x intensity ({:.3e}, {:.3e}, {:.3e}) {unit} is not finite and non-negative",
            c[0], c[1], c[2]
        ));
    }
    let max = c.iter().copied().fold(0.0, f64::max);
    if max > MAX_LIGHT {
        return Err(format!(
            "its colour x intensity reaches {max:.3e} {unit}, more than the {MAX_LIGHT:e} a light may give"
        ));
    }
    Ok(())
}

impl Builder<'_> {
    /// Why a scene without triangles has none: no mesh, or meshes whose
    /// triangles all have zero area (a node's transform collapsing them,
    /// or a scale below what f32 resolves).
    pub(super) fn no_triangles(&self) -> SceneError {
        if let Some(node) = self.collapsed {
            return SceneError::Node {
                file: self.file.clone(),
                node,
                message: format!(
                    "its transform collapses its mesh to a point or a line, and no other triangle is left ({} zero-area triangles): nothing to render",
                    self.degenerate
                ),
            };
        }
        self.scene_error(&if self.degenerate > 0 {
            format!(
                "all {} of its triangles have zero area in f32: the scene is smaller than f32 resolves (scale it up), or degenerate; nothing to render",
                self.degenerate
            )
        } else {
            "it has no geometry (no mesh with triangles in its scene): nothing to render".into()
        })
    }

    /// The scene's extent (`bounds`, the triangles') against
    /// [`MIN_DIAMETER`], [`MAX_DIAMETER`] and [`MIN_RELATIVE_DIAMETER`].
    pub(super) fn check_size(&self, bounds: (Vec3, Vec3)) -> Result<(), SceneError> {
        let (lo, hi) = (bounds.0.as_dvec3(), bounds.1.as_dvec3());
        let diameter = (hi - lo).length();
        let far = lo.abs().max(hi.abs()).max_element();
        let message = if diameter < MIN_DIAMETER {
            format!(
                "the scene is {diameter:.3e} m across, less than the {MIN_DIAMETER:e} m f32 resolves (scale it up)"
            )
        } else if !(diameter <= MAX_DIAMETER) {
            format!(
                "the scene is {diameter:.3e} m across, more than the {MAX_DIAMETER:e} m f32 holds"
            )
        } else if diameter < far * MIN_RELATIVE_DIAMETER {
            format!(
                "the scene is {diameter:.3e} m across, {far:.3e} m from the origin: f32 has fewer than 8 steps across it there (move it to the origin)"
            )
        } else {
            return Ok(());
        };
        Err(self.scene_error(&message))
    }

    /// Each light's power (in f64) against [`MAX_LIGHT`]: the emissive
    /// triangles' summed by material, the punctual lights' one by one (a
    /// directional light's on the scene's disk of `radius`).
    pub(super) fn check_power(&self, lights: &Lights, radius: f32) -> Result<(), SceneError> {
        let mut by_material: BTreeMap<u32, f64> = BTreeMap::new();
        for (&t, &area) in lights.emitters.iter().zip(&lights.emitter_area) {
            let m = self.tri_material[t as usize];
            let mat = &self.materials[m as usize];
            let sides = if mat.double_sided { 2.0 } else { 1.0 };
            *by_material.entry(m).or_default() +=
                std::f64::consts::PI * luminance64(mat.emission) * area as f64 * sides;
        }
        for (m, power) in by_material {
            if !(power <= MAX_LIGHT) {
                let label = self
                    .material_of_gltf
                    .iter()
                    .find(|(_, i)| **i == m)
                    .and_then(|(g, _)| *g)
                    .map_or("the default material".to_string(), |g| {
                        format!("material {g}")
                    });
                return Err(self.scene_error(&format!(
                    "{label}: its emissive triangles give {power:.3e} W, more than the {MAX_LIGHT:e} a light may give"
                )));
            }
        }
        for (l, index) in lights.punctual.iter().zip(&self.punctual_index) {
            let power = l.power(radius);
            if !(power <= MAX_LIGHT) {
                return Err(self.scene_error(&format!(
                    "light {index}: its power is {power:.3e} W, more than the {MAX_LIGHT:e} a light may give"
                )));
            }
        }
        Ok(())
    }
}
