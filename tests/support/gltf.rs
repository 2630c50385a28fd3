//! Small glTF 2.0 scenes written from code (one data-URI buffer, no
//! indices), for furnace, orientation and bad-input tests.

use base64::Engine;
use serde_json::{Value, json};

/// A triangle soup with one material.
pub struct Mesh {
    pub triangles: Vec<[[f32; 3]; 3]>,
    pub material: Value,
}

/// A glTF material JSON: Lambertian albedo, optional emission.
pub fn lambert(albedo: [f32; 3], emission: [f32; 3]) -> Value {
    json!({
        "pbrMetallicRoughness": {"baseColorFactor": [albedo[0], albedo[1], albedo[2], 1.0], "metallicFactor": 0.0},
        "emissiveFactor": emission,
        "extensions": {"KHR_materials_specular": {"specularFactor": 0.0}}
    })
}

/// The two triangles of the quad a, b, c, d (counter-clockwise seen from the front).
pub fn quad(a: [f32; 3], b: [f32; 3], c: [f32; 3], d: [f32; 3]) -> [[[f32; 3]; 3]; 2] {
    [[a, b, c], [a, c, d]]
}

/// The six faces of the box [lo, hi]^3 facing inwards.
pub fn inward_box(lo: f32, hi: f32) -> Vec<[[f32; 3]; 3]> {
    let (l, h) = (lo, hi);
    let mut t = Vec::new();
    // Each face listed counter-clockwise as seen from outside...
    t.extend(quad([l, l, l], [h, l, l], [h, l, h], [l, l, h])); // floor
    t.extend(quad([l, h, l], [l, h, h], [h, h, h], [h, h, l])); // ceiling
    t.extend(quad([l, l, l], [l, l, h], [l, h, h], [l, h, l])); // x = lo
    t.extend(quad([h, l, l], [h, h, l], [h, h, h], [h, l, h])); // x = hi
    t.extend(quad([l, l, l], [l, h, l], [h, h, l], [h, l, l])); // z = lo
    t.extend(quad([l, l, h], [h, l, h], [h, h, h], [l, h, h])); // z = hi
    // ... so reversed, each faces inwards.
    t.iter().map(|&[a, b, c]| [a, c, b]).collect()
}

/// A glTF JSON document: the meshes, and a perspective camera at
/// `camera` (looking down -Z) unless `None`.
pub fn document(meshes: &[Mesh], camera: Option<([f32; 3], f32)>) -> Value {
    let mut bytes: Vec<u8> = Vec::new();
    let (mut accessors, mut views, mut gl_meshes, mut nodes, mut materials) =
        (vec![], vec![], vec![], vec![], vec![]);
    for (i, m) in meshes.iter().enumerate() {
        let offset = bytes.len();
        let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
        for v in m.triangles.iter().flatten() {
            for k in 0..3 {
                bytes.extend_from_slice(&v[k].to_le_bytes());
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
        }
        views.push(json!({"buffer": 0, "byteOffset": offset, "byteLength": bytes.len() - offset}));
        accessors.push(
            json!({"bufferView": i, "componentType": 5126, "count": m.triangles.len() * 3,
            "type": "VEC3", "min": lo, "max": hi}),
        );
        materials.push(m.material.clone());
        gl_meshes.push(json!({"primitives": [{"attributes": {"POSITION": i}, "material": i}]}));
        nodes.push(json!({"mesh": i}));
    }
    if let Some((t, _)) = camera {
        nodes.push(json!({"camera": 0, "translation": t}));
    }
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bytes)
    );
    let mut doc = json!({
        "asset": {"version": "2.0"},
        "extensionsUsed": ["KHR_materials_specular"],
        "scene": 0,
        "scenes": [{"nodes": (0..nodes.len()).collect::<Vec<_>>()}],
        "nodes": nodes,
        "meshes": gl_meshes,
        "materials": materials,
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": bytes.len(), "uri": uri}],
    });
    if let Some((_, yfov)) = camera {
        doc["cameras"] =
            json!([{"type": "perspective", "perspective": {"yfov": yfov, "znear": 0.01}}]);
    }
    doc
}

/// The white furnace: a closed box, every face emitting `le` and
/// reflecting Lambertian `albedo`, seen from its centre.
pub fn furnace(albedo: f32, le: f32) -> Value {
    document(
        &[Mesh {
            triangles: inward_box(-1.0, 1.0),
            material: lambert([albedo; 3], [le; 3]),
        }],
        Some(([0.0, 0.0, 0.0], 1.2)),
    )
}

/// Writes `doc` to `dir/name` and returns the path.
pub fn write(dir: &std::path::Path, name: &str, doc: &Value) -> std::path::PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, serde_json::to_vec_pretty(doc).unwrap()).unwrap();
    p
}

/// The same scene as a binary glTF: buffer 0's data-URI bytes move into
/// the GLB's BIN chunk (glTF 2.0, section 4.4).
pub fn to_glb(doc: &Value) -> Vec<u8> {
    let mut doc = doc.clone();
    let uri = doc["buffers"][0]["uri"]
        .as_str()
        .expect("data URI buffer")
        .to_string();
    let payload = uri.split_once(";base64,").expect("base64 data URI").1;
    let mut bin = base64::engine::general_purpose::STANDARD
        .decode(payload)
        .unwrap();
    doc["buffers"][0].as_object_mut().unwrap().remove("uri");
    let mut json = serde_json::to_vec(&doc).unwrap();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}

/// A quad at z = `z` facing +Z (towards a camera at the origin), `half`
/// metres to each side.
pub fn facing_quad(z: f32, half: f32) -> Vec<[[f32; 3]; 3]> {
    let h = half;
    quad([-h, -h, z], [h, -h, z], [h, h, z], [-h, h, z]).to_vec()
}

/// Adds a `KHR_lights_punctual` light on a new root node at `translation`
/// with `rotation` (quaternion x, y, z, w).
pub fn add_punctual_light(
    doc: &mut Value,
    light: Value,
    translation: [f32; 3],
    rotation: [f32; 4],
) {
    doc["extensionsUsed"]
        .as_array_mut()
        .unwrap()
        .push(json!("KHR_lights_punctual"));
    doc["extensions"] = json!({"KHR_lights_punctual": {"lights": [light]}});
    let n = doc["nodes"].as_array().unwrap().len();
    doc["nodes"].as_array_mut().unwrap().push(json!({
        "translation": translation, "rotation": rotation,
        "extensions": {"KHR_lights_punctual": {"light": 0}}
    }));
    doc["scenes"][0]["nodes"]
        .as_array_mut()
        .unwrap()
        .push(json!(n));
}

/// A diffuse plane z = 0 (Lambertian `albedo`, 12 x 12 m) under a point
/// light of `intensity` at height 1, with an ideal mirror (F = 1) at
/// z = 2 facing it, seen by a camera at height 1.5 looking straight down
/// at [-1, 1]^2. The light the mirror sends down is that of the light's
/// image at height 3: one specular bounce, so exactly the caustic paths,
/// with radiance albedo / pi * I * 3 / (9 + rho^2)^(3/2) on the plane.
pub fn light_under_mirror(albedo: f32, intensity: f32) -> Value {
    let mirror = json!({
        "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 1.0, "roughnessFactor": 0.0}
    });
    let up = quad(
        [-6.0, -6.0, 0.0],
        [6.0, -6.0, 0.0],
        [6.0, 6.0, 0.0],
        [-6.0, 6.0, 0.0],
    );
    let down: Vec<[[f32; 3]; 3]> = quad(
        [-6.0, -6.0, 2.0],
        [6.0, -6.0, 2.0],
        [6.0, 6.0, 2.0],
        [-6.0, 6.0, 2.0],
    )
    .iter()
    .map(|&[a, b, c]| [a, c, b])
    .collect();
    let mut doc = document(
        &[
            Mesh {
                triangles: up.to_vec(),
                material: lambert([albedo; 3], [0.0; 3]),
            },
            Mesh {
                triangles: down,
                material: mirror,
            },
        ],
        Some(([0.0, 0.0, 1.5], (2.0f32 * (1.0f32 / 1.5).atan()))),
    );
    add_punctual_light(
        &mut doc,
        json!({"type": "point", "color": [1.0, 1.0, 1.0], "intensity": intensity}),
        [0.0, 0.0, 1.0],
        [0.0, 0.0, 0.0, 1.0],
    );
    doc
}

/// A grey corner (floor, back and left wall, Lambertian 0.7, 2 m wide, 2 to
/// 4 m in front of the camera at the origin, yfov 0.9) lit by one
/// punctual light at (0.3, 0.6, -2.6): a point (3 W/sr), a spot (6 W/sr,
/// cones 0.5 and 0.9 rad, turned towards the left wall) and a directional
/// light (irradiance 1.5, slanting down and left), by name.
pub fn punctual_corners() -> Vec<(&'static str, Value)> {
    let grey = lambert([0.7; 3], [0.0; 3]);
    let mut tris = Vec::new();
    tris.extend(quad(
        [-1.0, -1.0, -4.0],
        [-1.0, -1.0, -2.0],
        [1.0, -1.0, -2.0],
        [1.0, -1.0, -4.0],
    )); // floor, +y
    tris.extend(quad(
        [-1.0, -1.0, -4.0],
        [1.0, -1.0, -4.0],
        [1.0, 1.0, -4.0],
        [-1.0, 1.0, -4.0],
    )); // back, +z
    tris.extend(quad(
        [-1.0, -1.0, -4.0],
        [-1.0, 1.0, -4.0],
        [-1.0, 1.0, -2.0],
        [-1.0, -1.0, -2.0],
    )); // left, +x
    let lights = [
        (
            "point",
            json!({"type": "point", "intensity": 3.0}),
            [0.0, 0.0, 0.0, 1.0],
        ),
        (
            "spot",
            json!({"type": "spot", "intensity": 6.0, "spot": {"innerConeAngle": 0.5, "outerConeAngle": 0.9}}),
            [-0.3826834, 0.0, 0.0, 0.9238795],
        ),
        (
            "directional",
            json!({"type": "directional", "intensity": 1.5}),
            [-0.2705981, -0.2705981, -0.0729307, 0.9203438],
        ),
    ];
    lights
        .into_iter()
        .map(|(name, light, rotation)| {
            let mut doc = document(
                &[Mesh {
                    triangles: tris.clone(),
                    material: grey.clone(),
                }],
                Some(([0.0, 0.0, 0.0], 0.9)),
            );
            add_punctual_light(&mut doc, light, [0.3, 0.6, -2.6], rotation);
            (name, doc)
        })
        .collect()
}

/// Appends `bytes` as a new data-URI buffer and returns its index.
pub fn add_buffer(doc: &mut Value, bytes: &[u8]) -> usize {
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(bytes)
    );
    let buffers = doc["buffers"].as_array_mut().unwrap();
    buffers.push(json!({"byteLength": bytes.len(), "uri": uri}));
    buffers.len() - 1
}

/// Three points (or three vectors) a triangle.
pub type Triangle = [[f32; 3]; 3];

/// A UV sphere of `radius` at `centre`, `segments` around and `rings` from
/// pole to pole: its triangles and each vertex's exact sphere normal, both
/// facing out, or in when `inward` (a room inside the sphere).
pub fn uv_sphere(
    centre: [f32; 3],
    radius: f32,
    segments: u32,
    rings: u32,
    inward: bool,
) -> (Vec<Triangle>, Vec<Triangle>) {
    use std::f32::consts::PI;
    let unit = |i: u32, j: u32| -> [f32; 3] {
        let (theta, phi) = (
            PI * j as f32 / rings as f32,
            2.0 * PI * i as f32 / segments as f32,
        );
        [
            theta.sin() * phi.cos(),
            theta.cos(),
            -theta.sin() * phi.sin(),
        ]
    };
    let at = |n: [f32; 3]| [0, 1, 2].map(|k| centre[k] + radius * n[k]);
    let flip = |n: [f32; 3]| if inward { n.map(|v| -v) } else { n };
    let (mut tris, mut normals) = (Vec::new(), Vec::new());
    for j in 0..rings {
        for i in 0..segments {
            let (a, b, c, d) = (
                unit(i, j),
                unit(i, j + 1),
                unit(i + 1, j + 1),
                unit(i + 1, j),
            );
            // Counter-clockwise seen from outside; the poles' caps are one
            // triangle per segment.
            let mut faces = Vec::new();
            if j > 0 {
                faces.push([a, b, d]);
            }
            if j + 1 < rings {
                faces.push([b, c, d]);
            }
            for [p, q, r] in faces {
                let (q, r) = if inward { (r, q) } else { (q, r) };
                tris.push([at(p), at(q), at(r)]);
                normals.push([flip(p), flip(q), flip(r)]);
            }
        }
    }
    (tris, normals)
}

/// Gives mesh `mesh` of a [`document`] the vertex normals `normals` (one
/// triple per triangle, in the order of its triangles), as a NORMAL
/// attribute in a buffer of its own.
pub fn add_normals(doc: &mut Value, mesh: usize, normals: &[[[f32; 3]; 3]]) {
    let floats: Vec<f32> = normals.iter().flatten().flatten().copied().collect();
    add_attribute(doc, mesh, "NORMAL", "VEC3", &floats, normals.len() * 3);
}

/// Gives mesh `mesh` of a [`document`] the texture coordinates `uvs` (one
/// triple per triangle) as TEXCOORD_0.
pub fn add_uvs(doc: &mut Value, mesh: usize, uvs: &[[[f32; 2]; 3]]) {
    let floats: Vec<f32> = uvs.iter().flatten().flatten().copied().collect();
    add_attribute(doc, mesh, "TEXCOORD_0", "VEC2", &floats, uvs.len() * 3);
}

/// A float attribute `name` of `count` elements of `kind` for mesh `mesh`'s
/// first primitive, in a buffer of its own.
pub fn add_attribute(
    doc: &mut Value,
    mesh: usize,
    name: &str,
    kind: &str,
    floats: &[f32],
    count: usize,
) {
    let bytes: Vec<u8> = floats.iter().flat_map(|v| v.to_le_bytes()).collect();
    let buffer = add_buffer(doc, &bytes);
    let views = doc["bufferViews"].as_array_mut().unwrap();
    views.push(json!({"buffer": buffer, "byteLength": bytes.len()}));
    let view = views.len() - 1;
    let accessors = doc["accessors"].as_array_mut().unwrap();
    accessors.push(json!({"bufferView": view, "componentType": 5126,
        "count": count, "type": kind}));
    let accessor = accessors.len() - 1;
    doc["meshes"][mesh]["primitives"][0]["attributes"][name] = json!(accessor);
}

/// A `width` x `height` RGBA PNG of `texels` (rows top to bottom) as a
/// data URI.
pub fn png_data_uri(width: u32, height: u32, texels: &[[u8; 4]]) -> String {
    let mut img = image::RgbaImage::new(width, height);
    for (i, t) in texels.iter().enumerate() {
        img.put_pixel(i as u32 % width, i as u32 / width, image::Rgba(*t));
    }
    let mut png = std::io::Cursor::new(Vec::new());
    img.write_to(&mut png, image::ImageFormat::Png).unwrap();
    format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(png.into_inner())
    )
}
