//! Section 5 of docs/scene-conventions.md: glTF materials and their textures.

use super::{Builder, SceneError};
use crate::scene::material::{Material, classify};
use crate::scene::texture::{TexRef, Texture, Wrap, transform_matrix};
use glam::{Mat3, Vec3};

impl Builder<'_> {
    /// The scene material of a glTF material (loaded once), by index.
    pub(super) fn material(&mut self, m: gltf::Material) -> Result<u32, SceneError> {
        if let Some(&i) = self.material_of_gltf.get(&m.index()) {
            return Ok(i);
        }
        let pbr = m.pbr_metallic_roughness();
        let base = Vec3::from_slice(&pbr.base_color_factor()[..3]);
        let (specular, specular_color) = m
            .specular()
            .map(|s| (s.specular_factor(), Vec3::from(s.specular_color_factor())))
            .unwrap_or((1.0, Vec3::ONE));
        let kind = classify(
            m.transmission().map_or(0.0, |t| t.transmission_factor()),
            pbr.metallic_factor(),
            pbr.roughness_factor(),
            specular,
            specular_color,
            m.ior().unwrap_or(1.5),
            m.volume().is_some_and(|v| v.thickness_factor() > 0.0),
        );
        let emission = Vec3::from(m.emissive_factor()) * m.emissive_strength().unwrap_or(1.0);
        let label = m.index().map_or("the default material".to_string(), |i| {
            format!("material {i}")
        });
        if !base.is_finite()
            || !emission.is_finite()
            || base.min_element() < 0.0
            || emission.min_element() < 0.0
        {
            return Err(SceneError::Scene {
                file: self.file.clone(),
                message: format!("{label}: colour factors must be finite and non-negative"),
            });
        }
        if m.alpha_mode() != gltf::material::AlphaMode::Opaque {
            self.warn(format!(
                "{label}: alpha modes are ignored (treated as OPAQUE)"
            ));
        }
        if m.normal_texture().is_some() || m.occlusion_texture().is_some() {
            self.warn(format!(
                "{label}: normal and occlusion textures are ignored"
            ));
        }
        let material = Material {
            kind,
            base_color: base,
            base_color_tex: self.texture_ref(pbr.base_color_texture(), &label)?,
            metallic_roughness_tex: self.texture_ref(pbr.metallic_roughness_texture(), &label)?,
            emission,
            emissive_tex: self.texture_ref(m.emissive_texture(), &label)?,
            double_sided: m.double_sided(),
        };
        let i = self.materials.len() as u32;
        self.materials.push(material);
        self.material_of_gltf.insert(m.index(), i);
        Ok(i)
    }

    fn texture_ref(
        &mut self,
        info: Option<gltf::texture::Info>,
        label: &str,
    ) -> Result<Option<TexRef>, SceneError> {
        let Some(info) = info else { return Ok(None) };
        let (transform, tex_coord) = match info.texture_transform() {
            Some(t) => (
                transform_matrix(t.offset(), t.rotation(), t.scale()),
                t.tex_coord().unwrap_or(info.tex_coord()),
            ),
            None => (Mat3::IDENTITY, info.tex_coord()),
        };
        if tex_coord != 0 {
            self.warn(format!(
                "{label}: only TEXCOORD_0 is supported; TEXCOORD_{tex_coord} is read as 0"
            ));
        }
        let texture = info.texture();
        let index = match self.texture_of_gltf.get(&texture.index()) {
            Some(&i) => i,
            None => {
                let t = self.decode(&texture)?;
                let i = self.textures.len() as u32;
                self.textures.push(t);
                self.texture_of_gltf.insert(texture.index(), i);
                i
            }
        };
        Ok(Some(TexRef {
            texture: index,
            transform,
        }))
    }

    fn decode(&self, texture: &gltf::Texture) -> Result<Texture, SceneError> {
        let image = texture.source();
        let index = image.index();
        let err = |message: String| SceneError::Image {
            file: self.file.clone(),
            index,
            message,
        };
        let bytes: Vec<u8> = match image.source() {
            gltf::image::Source::View { view, .. } => {
                let data = self
                    .buffers
                    .get(view.buffer().index())
                    .ok_or_else(|| err("its buffer is missing".into()))?;
                data.get(view.offset()..view.offset() + view.length())
                    .ok_or_else(
                        || err("its buffer view reaches past the end of the buffer".into()),
                    )?
                    .to_vec()
            }
            gltf::image::Source::Uri { uri, .. } => self.uri_bytes(uri).map_err(err)?,
        };
        let img = image::load_from_memory(&bytes)
            .map_err(|e| err(format!("cannot decode: {e}")))?
            .to_rgba8();
        let (width, height) = img.dimensions();
        if width == 0 || height == 0 {
            return Err(err("is empty".into()));
        }
        let rgba = img.pixels().map(|p| p.0).collect();
        let sampler = texture.sampler();
        let wrap = |w: gltf::texture::WrappingMode| match w {
            gltf::texture::WrappingMode::ClampToEdge => Wrap::Clamp,
            gltf::texture::WrappingMode::MirroredRepeat => Wrap::Mirror,
            gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
        };
        Ok(Texture {
            width,
            height,
            rgba,
            wrap_s: wrap(sampler.wrap_s()),
            wrap_t: wrap(sampler.wrap_t()),
            nearest: sampler.mag_filter() == Some(gltf::texture::MagFilter::Nearest),
        })
    }
}

impl Material {
    pub fn is_textured(&self) -> bool {
        self.base_color_tex.is_some()
            || self.metallic_roughness_tex.is_some()
            || self.emissive_tex.is_some()
    }
}
