//! Section 5 of docs/scene-conventions.md: glTF materials and their textures.

use super::{Builder, SceneError};
use crate::scene::material::{Alpha, Material, MaterialKind, classify};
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
        // emissiveFactor x emissive_strength in f64: a product past f32's
        // range, or one past what a light may give (section 6).
        let strength = m.emissive_strength().unwrap_or(1.0) as f64;
        let exact = m.emissive_factor().map(|c| c as f64 * strength);
        super::limits::check_light_value(exact, "W/m^2/sr").map_err(|message| {
            SceneError::Scene {
                file: self.file.clone(),
                message: format!("{label}: emission: {message}"),
            }
        })?;
        let base_alpha = pbr.base_color_factor()[3];
        if !(0.0..=1.0).contains(&base_alpha) {
            return Err(SceneError::Scene {
                file: self.file.clone(),
                message: format!("{label}: baseColorFactor's alpha {base_alpha} is not in [0, 1]"),
            });
        }
        let base_color_tex = self.texture_ref(pbr.base_color_texture(), &label)?;
        let alpha = self.alpha(&m, &label, base_alpha, base_color_tex.is_some(), emission)?;
        if m.occlusion_texture().is_some() {
            // The transport computes occlusion itself; a baked one would
            // darken twice.
            self.warn(format!("{label}: occlusion textures are ignored"));
        }
        let (normal_tex, normal_scale) = match m.normal_texture() {
            Some(n) => {
                // The gltf crate reads KHR_texture_transform for every
                // texture but this one: its JSON is read here.
                let transform = n
                    .extension_value("KHR_texture_transform")
                    .map(json_transform);
                let scale = n.scale();
                if !scale.is_finite() {
                    return Err(SceneError::Scene {
                        file: self.file.clone(),
                        message: format!("{label}: normalTexture's scale {scale} is not finite"),
                    });
                }
                let tex = self.texture_use(n.texture(), n.tex_coord(), transform, &label)?;
                (Some(tex), scale)
            }
            None => (None, 1.0),
        };
        let absorption = self.absorption(&m, &label, kind)?;
        let material = Material {
            kind,
            base_color: base,
            base_color_tex,
            metallic_roughness_tex: self.texture_ref(pbr.metallic_roughness_texture(), &label)?,
            emission,
            emissive_tex: self.texture_ref(m.emissive_texture(), &label)?,
            normal_tex,
            normal_scale,
            double_sided: m.double_sided(),
            alpha,
            absorption,
            base_alpha,
        };
        let i = self.materials.len() as u32;
        self.materials.push(material);
        self.material_of_gltf.insert(m.index(), i);
        Ok(i)
    }

    /// glTF's alphaMode, made `Opaque` where the coverage cannot cut
    /// (a constant factor at or above the cutoff; BLEND's factor 1).
    /// Emitters stay whole: light sampling picks points by area alone.
    fn alpha(
        &mut self,
        m: &gltf::Material,
        label: &str,
        base_alpha: f32,
        textured: bool,
        emission: Vec3,
    ) -> Result<Alpha, SceneError> {
        use gltf::material::AlphaMode;
        let alpha = match m.alpha_mode() {
            AlphaMode::Opaque => return Ok(Alpha::Opaque),
            AlphaMode::Mask => {
                let cutoff = m.alpha_cutoff().unwrap_or(0.5);
                if !(cutoff.is_finite() && cutoff >= 0.0) {
                    return Err(SceneError::Scene {
                        file: self.file.clone(),
                        message: format!("{label}: alphaCutoff {cutoff} is not finite and >= 0"),
                    });
                }
                if !textured && base_alpha >= cutoff {
                    return Ok(Alpha::Opaque);
                }
                Alpha::Mask { cutoff }
            }
            AlphaMode::Blend if !textured && base_alpha >= 1.0 => return Ok(Alpha::Opaque),
            AlphaMode::Blend => Alpha::Blend,
        };
        if emission.max_element() > 0.0 {
            self.warn(format!(
                "{label}: an emissive material's alpha is ignored (it emits and blocks over its whole area)"
            ));
            return Ok(Alpha::Opaque);
        }
        Ok(alpha)
    }

    /// `KHR_materials_volume`'s attenuation as an absorption coefficient
    /// per metre, -ln(attenuationColor) / attenuationDistance; only a solid
    /// dielectric has an inside for it (warned about on other materials).
    fn absorption(
        &mut self,
        m: &gltf::Material,
        label: &str,
        kind: MaterialKind,
    ) -> Result<Vec3, SceneError> {
        let Some(v) = m.volume() else {
            return Ok(Vec3::ZERO);
        };
        let (color, distance) = (Vec3::from(v.attenuation_color()), v.attenuation_distance());
        if color == Vec3::ONE || distance == f32::INFINITY {
            return Ok(Vec3::ZERO);
        }
        let valid = color.is_finite()
            && color.min_element() >= 0.0
            && color.max_element() <= 1.0
            && distance > 0.0;
        if !valid {
            return Err(SceneError::Scene {
                file: self.file.clone(),
                message: format!(
                    "{label}: KHR_materials_volume's attenuationColor {color} must be in [0, 1] and attenuationDistance {distance} > 0"
                ),
            });
        }
        if !matches!(kind, MaterialKind::Dielectric { thin: false, .. }) {
            self.warn(format!(
                "{label}: attenuation is ignored: only a solid dielectric (transmission 1, thickness > 0) absorbs"
            ));
            return Ok(Vec3::ZERO);
        }
        // A colour of 0 absorbs all: an infinite coefficient, exp(-inf) = 0.
        Ok(-Vec3::new(color.x.ln(), color.y.ln(), color.z.ln()) / distance)
    }

    fn texture_ref(
        &mut self,
        info: Option<gltf::texture::Info>,
        label: &str,
    ) -> Result<Option<TexRef>, SceneError> {
        let Some(info) = info else { return Ok(None) };
        let transform = info.texture_transform().map(|t| {
            (
                transform_matrix(t.offset(), t.rotation(), t.scale()),
                t.tex_coord(),
            )
        });
        self.texture_use(info.texture(), info.tex_coord(), transform, label)
            .map(Some)
    }

    /// One use of `texture` by a material, with its `KHR_texture_transform`
    /// (the matrix, and the texture coordinate set it may name).
    fn texture_use(
        &mut self,
        texture: gltf::Texture,
        tex_coord: u32,
        transform: Option<(Mat3, Option<u32>)>,
        label: &str,
    ) -> Result<TexRef, SceneError> {
        let (transform, tex_coord) = match transform {
            Some((m, coord)) => (m, coord.unwrap_or(tex_coord)),
            None => (Mat3::IDENTITY, tex_coord),
        };
        if !transform.is_finite() {
            return Err(SceneError::Scene {
                file: self.file.clone(),
                message: format!("{label}: a KHR_texture_transform is not finite"),
            });
        }
        // Sets 0 and 1 are what glTF's exporters write (a second set for
        // baked maps); a file naming another reads set 0, with a warning.
        let set = if tex_coord > 1 {
            self.warn(format!(
                "{label}: only TEXCOORD_0 and TEXCOORD_1 are supported; TEXCOORD_{tex_coord} is read as 0"
            ));
            0
        } else {
            tex_coord as u8
        };
        let index = match self.texture_of_gltf.get(&texture.index()) {
            Some(&i) => i,
            None => {
                let t = self.texture(&texture)?;
                let i = self.textures.len() as u32;
                self.textures.push(t);
                self.texture_of_gltf.insert(texture.index(), i);
                i
            }
        };
        Ok(TexRef {
            texture: index,
            transform,
            set,
        })
    }

    /// A texture: its image's pixels (decoded once per image) and its sampler.
    fn texture(&mut self, texture: &gltf::Texture) -> Result<Texture, SceneError> {
        let (width, height, rgba) = self.decode(&texture.source())?;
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

    /// An image's pixels, if the scene's texel budget holds them: its size
    /// is read from its header before anything is decoded, and bytes
    /// decoded once are not decoded again.
    fn decode(&mut self, image: &gltf::Image) -> Result<super::Pixels, SceneError> {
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
        let key = *blake3::hash(&bytes).as_bytes();
        if let Some(d) = self.decoded.get(&key) {
            return Ok(d.clone());
        }
        let reader = || {
            image::ImageReader::new(std::io::Cursor::new(&bytes))
                .with_guessed_format()
                .map_err(|e| err(format!("cannot decode: {e}")))
        };
        let (width, height) = reader()?
            .into_dimensions()
            .map_err(|e| err(format!("cannot decode: {e}")))?;
        if width == 0 || height == 0 {
            return Err(err("is empty".into()));
        }
        let texels = self.texels + width as u64 * height as u64;
        if texels > MAX_TEXELS {
            return Err(err(format!(
                "{width} x {height} texels would bring the scene's images to {texels}, more than the {MAX_TEXELS} (2^28, 1 GiB of RGBA) a scene may hold"
            )));
        }
        self.texels = texels;
        let img = reader()?
            .decode()
            .map_err(|e| err(format!("cannot decode: {e}")))?
            .into_rgba8();
        if img.dimensions() != (width, height) {
            return Err(err("decodes to another size than its header says".into()));
        }
        let rgba: std::sync::Arc<[[u8; 4]]> = img.pixels().map(|p| p.0).collect();
        self.decoded.insert(key, (width, height, rgba.clone()));
        Ok((width, height, rgba))
    }
}

/// The most texels a scene's images hold together, decoded (RGBA, a
/// byte a channel): 2^28, sixteen 4096 x 4096 images.
pub const MAX_TEXELS: u64 = 1 << 28;

impl Material {
    /// Which texture coordinate sets (0, 1) the material's textures read.
    pub fn uv_sets(&self) -> [bool; 2] {
        let mut sets = [false; 2];
        for t in [
            &self.base_color_tex,
            &self.metallic_roughness_tex,
            &self.emissive_tex,
            &self.normal_tex,
        ]
        .into_iter()
        .flatten()
        {
            sets[t.set as usize] = true;
        }
        sets
    }
}

/// `KHR_texture_transform` from its JSON (defaults as the extension has
/// them: offset 0, rotation 0, scale 1).
fn json_transform(t: &gltf::json::Value) -> (Mat3, Option<u32>) {
    let pair = |key: &str, default: f32| {
        let v = t.get(key).and_then(|v| v.as_array());
        let at = |i: usize| {
            v.and_then(|v| v.get(i))
                .and_then(|x| x.as_f64())
                .map_or(default, |x| x as f32)
        };
        [at(0), at(1)]
    };
    let rotation = t.get("rotation").and_then(|r| r.as_f64()).unwrap_or(0.0) as f32;
    let coord = t.get("texCoord").and_then(|c| c.as_u64()).map(|c| c as u32);
    (
        transform_matrix(pair("offset", 0.0), rotation, pair("scale", 1.0)),
        coord,
    )
}
