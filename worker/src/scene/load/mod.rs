//! glTF 2.0 to [`Scene`], following docs/scene-conventions.md section by
//! section. Every failure names the file and the offending element; nothing
//! here panics on bad input.

mod accessor;
mod animation;
mod finish;
mod limits;
mod materials;
mod mesh;
mod nodes;
mod quantized;
mod tangents;

use super::light::Punctual;
use super::material::Material;
use super::texture::Texture;
use super::{Camera, Scene};
use base64::Engine;
use glam::{Mat3, Mat4, Vec2, Vec3};
use sppm_proto::pb::SceneBundle;
use std::collections::HashMap;

/// Why a scene cannot be rendered; the message names the file and element.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{file}: not a valid glTF 2.0 file: {message}")]
    Gltf { file: String, message: String },
    #[error("{file}: buffer {index}: {message}")]
    Buffer {
        file: String,
        index: usize,
        message: String,
    },
    #[error("{file}: mesh {mesh} ({name}) primitive {primitive}: {message}")]
    Primitive {
        file: String,
        mesh: usize,
        name: String,
        primitive: usize,
        message: String,
    },
    #[error("{file}: image {index}: {message}")]
    Image {
        file: String,
        index: usize,
        message: String,
    },
    #[error("{file}: node {node}: {message}")]
    Node {
        file: String,
        node: usize,
        message: String,
    },
    #[error("{file}: {message}")]
    Scene { file: String, message: String },
    #[error(transparent)]
    Bundle(#[from] sppm_proto::bundle::BundleError),
}

/// The glTF extensions this loader reads (docs/scene-conventions.md,
/// section 1); a file that requires any other is refused.
const SUPPORTED_EXTENSIONS: [&str; 8] = [
    "KHR_mesh_quantization",
    "KHR_materials_transmission",
    "KHR_materials_ior",
    "KHR_materials_emissive_strength",
    "KHR_materials_specular",
    "KHR_materials_volume",
    "KHR_lights_punctual",
    "KHR_texture_transform",
];

/// Loads a scene from its bundle (the glTF and every file it names).
pub fn load(bundle: &SceneBundle) -> Result<Scene, SceneError> {
    let file = bundle.main_name.clone();
    let gltf = parse(&bundle.main).map_err(|message| SceneError::Gltf {
        file: file.clone(),
        message,
    })?;
    let mut b = Builder {
        file,
        bundle,
        buffers: Vec::new(),
        warnings: Vec::new(),
        tris: Vec::new(),
        tri_material: Vec::new(),
        tri_uv: [Vec::new(), Vec::new()],
        tri_ns: Vec::new(),
        tri_tangents: Vec::new(),
        quantized: gltf
            .document
            .extensions_used()
            .any(|e| e == "KHR_mesh_quantization"),
        materials: Vec::new(),
        material_of_gltf: HashMap::new(),
        textures: Vec::new(),
        texture_of_gltf: HashMap::new(),
        decoded: HashMap::new(),
        texels: 0,
        punctual: Vec::new(),
        camera: None,
        degenerate: 0,
        collapsed: None,
        punctual_index: Vec::new(),
        animated: None,
    };
    b.load_buffers(&gltf)?;
    b.warn_unsupported(&gltf.document);
    let scene = gltf
        .document
        .default_scene()
        .or_else(|| gltf.document.scenes().next())
        .ok_or_else(|| b.scene_error("it has no scene"))?;
    nodes::check_trees(&gltf.document, &scene).map_err(|(node, message)| SceneError::Node {
        file: b.file.clone(),
        node,
        message,
    })?;
    if gltf.document.animations().next().is_some() {
        b.animated = Some(b.animation(&gltf.document, &scene)?);
    }
    for node in scene.nodes() {
        b.visit(&node, Mat4::IDENTITY)?;
    }
    b.finish()
}

/// The glTF or GLB file, validated. The gltf crate's own validation
/// indexes the accessors by each POSITION attribute before it has checked
/// that index (a panic, found by the fuzz target `gltf_loader`): those
/// indices are checked here first.
fn parse(bytes: &[u8]) -> Result<gltf::Gltf, String> {
    let raw = gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| e.to_string())?;
    let mut json = raw.document.into_json();
    // A required extension changes what the data mean (Draco-compressed
    // buffers, Basis textures, quantized attributes): rendering without it
    // would be a wrong image, so the file is refused by the extension's name.
    for (i, ext) in json.extensions_required.iter().enumerate() {
        if !SUPPORTED_EXTENSIONS.contains(&ext.as_str()) {
            return Err(format!(
                "extensionsRequired[{i}]: {ext} is required by the file but not supported (supported: {})",
                SUPPORTED_EXTENSIONS.join(", ")
            ));
        }
    }
    // Checked: the gltf crate's own list omits KHR_materials_specular and
    // KHR_materials_volume, which it reads, and would refuse them.
    json.extensions_required.clear();
    let accessors = json.accessors.len();
    for (m, mesh) in json.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            for (semantic, index) in &primitive.attributes {
                if index.value() >= accessors {
                    return Err(format!(
                        "meshes[{m}].primitives[{p}].attributes.{}: accessor {} does not exist (the file has {accessors})",
                        match semantic {
                            gltf::json::validation::Checked::Valid(s) => s.to_string(),
                            gltf::json::validation::Checked::Invalid => "?".into(),
                        },
                        index.value()
                    ));
                }
            }
        }
    }
    let document = gltf::Document::from_json(json).map_err(|e| e.to_string())?;
    Ok(gltf::Gltf {
        document,
        blob: raw.blob,
    })
}

/// An image decoded: width, height and its texels, shared by its textures.
type Pixels = (u32, u32, std::sync::Arc<[[u8; 4]]>);

struct Builder<'a> {
    file: String,
    bundle: &'a SceneBundle,
    buffers: Vec<Vec<u8>>,
    warnings: Vec<String>,
    tris: Vec<[Vec3; 3]>,
    tri_material: Vec<u32>,
    tri_uv: [Vec<[Vec2; 3]>; 2],
    /// Shading normals, once some primitive has them (then for every
    /// triangle: the geometric normal where there are none).
    tri_ns: Vec<[Vec3; 3]>,
    /// Whether the file uses `KHR_mesh_quantization` (integer attributes).
    quantized: bool,
    /// Normal maps' tangent frames, once some primitive has one.
    tri_tangents: Vec<[glam::Vec4; 3]>,
    materials: Vec<Material>,
    material_of_gltf: HashMap<Option<usize>, u32>,
    textures: Vec<Texture>,
    texture_of_gltf: HashMap<usize, u32>,
    /// Decoded pixels by the hash of the encoded image: decoded once
    /// however many images and textures name the same bytes (one 262 KB
    /// PNG named by four images kept 1 GB).
    decoded: HashMap<[u8; 32], Pixels>,
    /// Texels decoded so far, against [`materials::MAX_TEXELS`].
    texels: u64,
    punctual: Vec<Punctual>,
    camera: Option<Camera>,
    degenerate: usize,
    /// The first node with a mesh whose transform is singular and left
    /// none of its triangles, for the message of a scene with none.
    collapsed: Option<usize>,
    /// The glTF index of each light in `punctual`, for messages.
    punctual_index: Vec<usize>,
    /// Only for scenes with animations.
    animated: Option<super::animation::Animated>,
}

impl Builder<'_> {
    fn scene_error(&self, message: &str) -> SceneError {
        SceneError::Scene {
            file: self.file.clone(),
            message: message.to_string(),
        }
    }

    fn warn(&mut self, w: String) {
        if !self.warnings.contains(&w) {
            self.warnings.push(w);
        }
    }

    /// Section 1: buffers from the GLB chunk, `data:` URIs or the bundle's files.
    fn load_buffers(&mut self, gltf: &gltf::Gltf) -> Result<(), SceneError> {
        for buffer in gltf.buffers() {
            let index = buffer.index();
            let err = |message: String| SceneError::Buffer {
                file: self.file.clone(),
                index,
                message,
            };
            let data = match buffer.source() {
                gltf::buffer::Source::Bin => gltf.blob.clone().ok_or_else(|| {
                    err("refers to the GLB binary chunk, but there is none".into())
                })?,
                gltf::buffer::Source::Uri(uri) => self.uri_bytes(uri).map_err(err)?,
            };
            if data.len() < buffer.length() {
                return Err(err(format!(
                    "has {} bytes, but its byteLength is {}",
                    data.len(),
                    buffer.length()
                )));
            }
            self.buffers.push(data);
        }
        Ok(())
    }

    fn uri_bytes(&self, uri: &str) -> Result<Vec<u8>, String> {
        if let Some(rest) = uri.strip_prefix("data:") {
            let (_, payload) = rest
                .split_once(";base64,")
                .ok_or_else(|| format!("data URI is not base64: {:.40}", uri))?;
            return base64::engine::general_purpose::STANDARD
                .decode(payload)
                .map_err(|e| format!("data URI: bad base64: {e}"));
        }
        self.bundle
            .file(uri)
            .map(<[u8]>::to_vec)
            .ok_or_else(|| format!("file {uri:?} is missing"))
    }

    /// An optional extension this loader does not read is one warning by
    /// name: the file renders as if it were absent, which the glTF
    /// specification allows for an extension that is not required.
    fn warn_unsupported(&mut self, doc: &gltf::Document) {
        for ext in doc.extensions_used() {
            if !SUPPORTED_EXTENSIONS.contains(&ext) {
                self.warn(format!("extension {ext} is not supported and is ignored"));
            }
        }
        if doc.skins().next().is_some() {
            self.warn("skins are ignored".into());
        }
    }

    /// Section 2: depth-first pre-order, world = parent * local.
    fn visit(&mut self, node: &gltf::Node, parent: Mat4) -> Result<(), SceneError> {
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if !world.is_finite() {
            return Err(SceneError::Node {
                file: self.file.clone(),
                node: node.index(),
                message: "its transform is not finite".into(),
            });
        }
        if let Some(cam) = node.camera() {
            let first = self.camera.is_none();
            self.camera_from(node, &cam, world)?;
            if let Some(a) = self
                .animated
                .as_mut()
                .filter(|_| first && self.camera.is_some())
            {
                a.camera_node = Some(node.index());
            }
        }
        if let Some(light) = node.light() {
            let before = self.punctual.len();
            self.light_from(&light, world)?;
            if let (Some(a), Some(l)) = (self.animated.as_mut(), self.punctual.get(before)) {
                // The same light in its node's own frame, for re-posing.
                let local = l.transformed(&world.inverse());
                a.lights.push((node.index(), local));
            }
        }
        if let Some(mesh) = node.mesh() {
            if node.skin().is_some() || mesh.weights().is_some() {
                self.warn(format!(
                    "mesh {}: skins and morph targets are ignored",
                    mesh.index()
                ));
            }
            let (before, dropped) = (self.tris.len(), self.degenerate);
            for prim in mesh.primitives() {
                self.primitive(&mesh, &prim, world, node.index())?;
            }
            // In f64: a scale of 1e-30 is tiny, not singular (its f32
            // determinant underflows to 0).
            let singular = glam::DMat3::from_mat4(world.as_dmat4()).determinant() == 0.0;
            if singular && self.tris.len() == before && self.degenerate > dropped {
                self.collapsed.get_or_insert(node.index());
            }
        }
        for child in node.children() {
            self.visit(&child, world)?;
        }
        Ok(())
    }

    /// Section 4: the first perspective camera in traversal order.
    fn camera_from(
        &mut self,
        node: &gltf::Node,
        cam: &gltf::Camera,
        world: Mat4,
    ) -> Result<(), SceneError> {
        if self.camera.is_some() {
            return Ok(());
        }
        let gltf::camera::Projection::Perspective(p) = cam.projection() else {
            self.warn(format!(
                "camera {} is orthographic and is ignored",
                cam.index()
            ));
            return Ok(());
        };
        let yfov = p.yfov();
        if !(yfov > 0.0 && yfov < std::f32::consts::PI) {
            return Err(SceneError::Node {
                file: self.file.clone(),
                node: node.index(),
                message: format!("camera yfov {yfov} is not in (0, pi)"),
            });
        }
        // The transform is rigid by convention; strip any scale so the
        // basis stays orthonormal.
        let m = Mat3::from_mat4(world);
        let rotation = Mat3::from_cols(
            m.x_axis.normalize_or_zero(),
            m.y_axis.normalize_or_zero(),
            m.z_axis.normalize_or_zero(),
        );
        if rotation.determinant().abs() < 0.5 {
            return Err(SceneError::Node {
                file: self.file.clone(),
                node: node.index(),
                message: "the camera's transform is degenerate".into(),
            });
        }
        // Section 6b: a thin lens from the camera's (or its node's) extras.
        let extras = |e: &gltf::json::Extras| {
            e.as_ref()
                .and_then(|r| serde_json::from_str::<serde_json::Value>(r.get()).ok())
        };
        let ex = extras(cam.extras()).or_else(|| extras(node.extras()));
        let number = |key: &str| ex.as_ref().and_then(|v| v.get(key)).map(|v| v.as_f64());
        let bad = |message: String| SceneError::Node {
            file: self.file.clone(),
            node: node.index(),
            message,
        };
        let aperture_radius = match number("aperture_radius") {
            None => 0.0,
            Some(Some(a)) if a.is_finite() && a >= 0.0 => a as f32,
            Some(_) => {
                return Err(bad(
                    "camera extras: aperture_radius must be a number >= 0".into()
                ));
            }
        };
        let focus_distance = match number("focus_distance") {
            None => 0.0, // resolved in `finish`
            Some(Some(f)) if f.is_finite() && f > 0.0 => f as f32,
            Some(_) => {
                return Err(bad(
                    "camera extras: focus_distance must be a number > 0".into()
                ));
            }
        };
        self.camera = Some(Camera {
            position: world.w_axis.truncate(),
            rotation,
            yfov,
            aspect_ratio: p.aspect_ratio().filter(|a| *a > 0.0 && a.is_finite()),
            aperture_radius,
            focus_distance,
        });
        Ok(())
    }

    fn light_from(
        &mut self,
        light: &gltf::khr_lights_punctual::Light,
        world: Mat4,
    ) -> Result<(), SceneError> {
        use gltf::khr_lights_punctual::Kind;
        // Multiplied in f64 first: a product past f32's range became an
        // infinite power, and the light was dropped as if there were none.
        let exact = light.color().map(|c| c as f64 * light.intensity() as f64);
        let unit = match light.kind() {
            Kind::Directional => "W/m^2",
            _ => "W/sr",
        };
        limits::check_light_value(exact, unit)
            .map_err(|message| self.scene_error(&format!("light {}: {message}", light.index())))?;
        let power = Vec3::from(light.color()) * light.intensity();
        self.punctual_index.push(light.index());
        let position = world.w_axis.truncate();
        let direction = (-world.z_axis.truncate()).normalize_or_zero();
        self.punctual.push(match light.kind() {
            Kind::Point => Punctual::Point {
                position,
                intensity: power,
            },
            Kind::Spot {
                inner_cone_angle,
                outer_cone_angle,
            } => {
                let (ci, co) = (inner_cone_angle.cos(), outer_cone_angle.cos());
                let scale = 1.0 / (ci - co).max(1e-3);
                Punctual::Spot {
                    position,
                    direction,
                    intensity: power,
                    scale,
                    offset: -co * scale,
                    cos_outer: co,
                }
            }
            Kind::Directional => Punctual::Directional {
                direction,
                irradiance: power,
            },
        });
        Ok(())
    }
}
