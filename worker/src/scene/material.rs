//! Materials as docs/scene-conventions.md classifies them (section 5), and the
//! BSDF and emission they give at a surface point.

use super::texture::{Encoding, TexRef, Texture, Uvs};
use crate::bsdf::{Bsdf, Dielectric, Lambert, MIN_ALPHA, Mirror, Pbr};
use glam::Vec3;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MaterialKind {
    /// `transmissionFactor` 1: a smooth interface with relative IOR `eta`;
    /// `thin` without `KHR_materials_volume`.
    Dielectric { eta: f32, thin: bool },
    /// metallic 1, roughness 0.
    Mirror,
    /// metallic 0 and `specularFactor` 0.
    Lambert,
    /// Everything else: glTF Appendix B.
    Pbr {
        metallic: f32,
        roughness: f32,
        /// ((ior - 1) / (ior + 1))^2 * specularColorFactor, clamped to 1, * specularFactor.
        f0_dielectric: Vec3,
        /// specularFactor.
        f90_dielectric: f32,
    },
}

impl MaterialKind {
    /// Whether its BSDF is a delta one (a mirror, glass) wherever it is.
    pub fn is_delta(&self) -> bool {
        matches!(self, MaterialKind::Dielectric { .. } | MaterialKind::Mirror)
    }
}

/// glTF's `alphaMode`: how the coverage (base colour alpha) cuts a surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Alpha {
    Opaque,
    /// There where the coverage is at least `cutoff`, absent elsewhere.
    Mask {
        cutoff: f32,
    },
    /// Stochastic transparency: a ray meets the surface with probability
    /// equal to the coverage, and passes through it otherwise.
    Blend,
}

#[derive(Clone, Debug)]
pub struct Material {
    pub kind: MaterialKind,
    /// Linear `baseColorFactor` RGB.
    pub base_color: Vec3,
    pub base_color_tex: Option<TexRef>,
    /// Metallic in B, roughness in G (only used by `Pbr`).
    pub metallic_roughness_tex: Option<TexRef>,
    /// `emissiveFactor` * `emissiveStrength`.
    pub emission: Vec3,
    pub emissive_tex: Option<TexRef>,
    /// The tangent-space normal texture (`normalTexture`) and its `scale`.
    pub normal_tex: Option<TexRef>,
    pub normal_scale: f32,
    pub double_sided: bool,
    pub alpha: Alpha,
    /// Beer–Lambert absorption inside a solid dielectric, per metre:
    /// -ln(attenuationColor) / attenuationDistance (`KHR_materials_volume`);
    /// zero for every other material.
    pub absorption: Vec3,
    /// `baseColorFactor`'s alpha, times the base colour texture's alpha
    /// for the coverage.
    pub base_alpha: f32,
}

impl Default for Material {
    /// glTF's default material: white, metallic 1, roughness 1.
    fn default() -> Self {
        Material {
            kind: MaterialKind::Pbr {
                metallic: 1.0,
                roughness: 1.0,
                f0_dielectric: Vec3::splat(0.04),
                f90_dielectric: 1.0,
            },
            base_color: Vec3::ONE,
            base_color_tex: None,
            metallic_roughness_tex: None,
            emission: Vec3::ZERO,
            emissive_tex: None,
            normal_tex: None,
            normal_scale: 1.0,
            double_sided: false,
            alpha: Alpha::Opaque,
            absorption: Vec3::ZERO,
            base_alpha: 1.0,
        }
    }
}

/// The conventions' classification, made on the factors (section 5).
pub fn classify(
    transmission: f32,
    metallic: f32,
    roughness: f32,
    specular: f32,
    specular_color: Vec3,
    ior: f32,
    has_volume: bool,
) -> MaterialKind {
    if transmission == 1.0 {
        MaterialKind::Dielectric {
            eta: ior,
            thin: !has_volume,
        }
    } else if metallic == 1.0 && roughness == 0.0 {
        MaterialKind::Mirror
    } else if metallic == 0.0 && specular == 0.0 {
        MaterialKind::Lambert
    } else {
        let r0 = ((ior - 1.0) / (ior + 1.0)).powi(2);
        MaterialKind::Pbr {
            metallic,
            roughness,
            f0_dielectric: (specular_color * r0).min(Vec3::ONE) * specular,
            f90_dielectric: specular,
        }
    }
}

impl Material {
    pub fn is_emissive(&self) -> bool {
        self.emission.max_element() > 0.0
    }

    fn texel(tex: &Option<TexRef>, textures: &[Texture], uv: Uvs, enc: Encoding) -> Vec3 {
        match tex {
            Some(t) => textures[t.texture as usize]
                .lookup(t.uv(uv), enc)
                .truncate(),
            None => Vec3::ONE,
        }
    }

    /// The BSDF at texture coordinates `uv`.
    pub fn bsdf(&self, textures: &[Texture], uv: Uvs) -> Bsdf {
        let c = self.base_color * Self::texel(&self.base_color_tex, textures, uv, Encoding::Srgb);
        match self.kind {
            MaterialKind::Lambert => Bsdf::Lambert(Lambert { albedo: c }),
            MaterialKind::Mirror => Bsdf::Mirror(Mirror { color: c }),
            MaterialKind::Dielectric { eta, thin } => Bsdf::Dielectric(Dielectric { eta, thin }),
            MaterialKind::Pbr {
                metallic,
                roughness,
                f0_dielectric,
                f90_dielectric,
            } => {
                let mr = Self::texel(&self.metallic_roughness_tex, textures, uv, Encoding::Linear);
                let roughness = (roughness * mr.y).clamp(0.0, 1.0);
                Bsdf::Pbr(Pbr {
                    base: c,
                    metallic: (metallic * mr.z).clamp(0.0, 1.0),
                    alpha: (roughness * roughness).max(MIN_ALPHA),
                    f0_dielectric,
                    f90_dielectric,
                })
            }
        }
    }

    /// The coverage at texture coordinates `uv`: `baseColorFactor`'s alpha
    /// times the base colour texture's (alpha is linear in glTF).
    #[inline]
    pub fn coverage(&self, textures: &[Texture], uv: Uvs) -> f32 {
        match &self.base_color_tex {
            Some(t) => {
                self.base_alpha
                    * textures[t.texture as usize]
                        .lookup(t.uv(uv), Encoding::Linear)
                        .w
            }
            None => self.base_alpha,
        }
    }

    /// Emitted radiance towards a viewer on the `front` (or back) side.
    #[inline]
    pub fn emitted(&self, textures: &[Texture], uv: Uvs, front: bool) -> Vec3 {
        if !(front || self.double_sided) || !self.is_emissive() {
            return Vec3::ZERO;
        }
        self.emission * Self::texel(&self.emissive_tex, textures, uv, Encoding::Srgb)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classification_follows_the_conventions_in_order() {
        let one = Vec3::ONE;
        assert_eq!(
            classify(1.0, 1.0, 0.0, 1.0, one, 1.5, true),
            MaterialKind::Dielectric {
                eta: 1.5,
                thin: false
            }
        );
        assert_eq!(
            classify(1.0, 0.0, 1.0, 1.0, one, 1.33, false),
            MaterialKind::Dielectric {
                eta: 1.33,
                thin: true
            }
        );
        assert_eq!(
            classify(0.0, 1.0, 0.0, 1.0, one, 1.5, false),
            MaterialKind::Mirror
        );
        assert_eq!(
            classify(0.0, 0.0, 1.0, 0.0, one, 1.5, false),
            MaterialKind::Lambert
        );
        match classify(0.0, 0.0, 0.5, 1.0, one, 1.5, false) {
            MaterialKind::Pbr { f0_dielectric, .. } => {
                assert!((f0_dielectric - Vec3::splat(0.04)).length() < 1e-6)
            }
            k => panic!("expected the glTF BRDF, got {k:?}"),
        }
    }

    #[test]
    fn emission_is_one_sided_unless_double_sided() {
        let mut m = Material {
            emission: Vec3::new(17.0, 12.0, 4.0),
            ..Material::default()
        };
        assert_eq!(
            m.emitted(&[], [glam::Vec2::ZERO; 2], true),
            Vec3::new(17.0, 12.0, 4.0)
        );
        assert_eq!(m.emitted(&[], [glam::Vec2::ZERO; 2], false), Vec3::ZERO);
        m.double_sided = true;
        assert_eq!(
            m.emitted(&[], [glam::Vec2::ZERO; 2], false),
            Vec3::new(17.0, 12.0, 4.0)
        );
    }
}
