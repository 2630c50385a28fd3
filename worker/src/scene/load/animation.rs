//! docs/scene-conventions.md, section 6b: glTF animations read into [`Animated`], checked.

use super::{Builder, SceneError};
use crate::scene::animation::{Animated, Channel, Interpolation, NodeRest, Path};
use glam::{Quat, Vec3, Vec4};

impl Builder<'_> {
    pub(super) fn animation(
        &mut self,
        doc: &gltf::Document,
        scene: &gltf::Scene,
    ) -> Result<Animated, SceneError> {
        let nodes = doc
            .nodes()
            .map(|n| {
                let (t, r, s) = n.transform().decomposed();
                NodeRest {
                    translation: Vec3::from(t),
                    rotation: Quat::from_array(r),
                    scale: Vec3::from(s),
                    children: n.children().map(|c| c.index()).collect(),
                }
            })
            .collect();
        let mut channels = Vec::new();
        let buffers = &self.buffers;
        for anim in doc.animations() {
            for ch in anim.channels() {
                let err = |message: String| SceneError::Scene {
                    file: self.file.clone(),
                    message: format!(
                        "animation {} channel {}: {message}",
                        anim.index(),
                        ch.index()
                    ),
                };
                let path = match ch.target().property() {
                    gltf::animation::Property::Translation => Path::Translation,
                    gltf::animation::Property::Rotation => Path::Rotation,
                    gltf::animation::Property::Scale => Path::Scale,
                    gltf::animation::Property::MorphTargetWeights => continue,
                };
                let interpolation = match ch.sampler().interpolation() {
                    gltf::animation::Interpolation::Linear => Interpolation::Linear,
                    gltf::animation::Interpolation::Step => Interpolation::Step,
                    gltf::animation::Interpolation::CubicSpline => Interpolation::CubicSpline,
                };
                super::accessor::check_accessor(&ch.sampler().input(), "input", buffers)
                    .map_err(err)?;
                super::accessor::check_accessor(&ch.sampler().output(), "output", buffers)
                    .map_err(err)?;
                let reader = ch.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
                let times: Vec<f32> = reader
                    .read_inputs()
                    .ok_or_else(|| {
                        err("its input accessor reaches past the end of its buffer".into())
                    })?
                    .collect();
                let values: Vec<Vec4> = match reader.read_outputs().ok_or_else(|| {
                    err("its output accessor reaches past the end of its buffer".into())
                })? {
                    gltf::animation::util::ReadOutputs::Translations(it)
                    | gltf::animation::util::ReadOutputs::Scales(it) => {
                        it.map(|v| Vec3::from(v).extend(0.0)).collect()
                    }
                    gltf::animation::util::ReadOutputs::Rotations(r) => {
                        r.into_f32().map(Vec4::from).collect()
                    }
                    gltf::animation::util::ReadOutputs::MorphTargetWeights(_) => continue,
                };
                let per_key = if interpolation == Interpolation::CubicSpline {
                    3
                } else {
                    1
                };
                if times.is_empty() || values.len() != times.len() * per_key {
                    return Err(err(format!(
                        "{} keys but {} values",
                        times.len(),
                        values.len()
                    )));
                }
                if times.iter().any(|t| !t.is_finite()) || times.windows(2).any(|w| w[1] < w[0]) {
                    return Err(err("key times must be finite and increasing".into()));
                }
                if values.iter().any(|v| !v.is_finite()) {
                    return Err(err("a key value is not finite".into()));
                }
                channels.push(Channel {
                    node: ch.target().node().index(),
                    path,
                    interpolation,
                    times,
                    values,
                });
            }
        }
        if doc.animations().any(|a| {
            a.channels()
                .any(|c| c.target().property() == gltf::animation::Property::MorphTargetWeights)
        }) {
            self.warn("morph-target weight animations are ignored".into());
        }
        Ok(Animated {
            nodes,
            roots: scene.nodes().map(|n| n.index()).collect(),
            channels,
            ..Default::default()
        })
    }
}
