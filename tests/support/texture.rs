//! Textures and texture coordinates added to the scenes of `gltf`: PNG
//! images as data URIs, and a TEXCOORD_0 attribute per mesh.

use base64::Engine;
use serde_json::{Value, json};

/// An 8-bit RGB PNG of `width` x `height` texels, row by row from the top.
pub fn png(width: u32, height: u32, texels: &[[u8; 3]]) -> Vec<u8> {
    assert_eq!(texels.len(), (width * height) as usize);
    let img = ::image::RgbImage::from_fn(width, height, |x, y| {
        ::image::Rgb(texels[(y * width + x) as usize])
    });
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, ::image::ImageFormat::Png)
        .expect("encode PNG");
    out.into_inner()
}

/// The sRGB transfer function's inverse (IEC 61966-2-1), as glTF asks for
/// base colour and emissive texels.
pub fn srgb_to_linear(v: u8) -> f64 {
    let c = v as f64 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn data_uri(mime: &str, bytes: &[u8]) -> String {
    format!(
        "data:{mime};base64,{}",
        base64::engine::general_purpose::STANDARD.encode(bytes)
    )
}

/// Adds `png` as an image with a sampler (nearest or bilinear magnification,
/// repeat wrapping) and returns the new texture's index.
pub fn add_texture(doc: &mut Value, png: &[u8], nearest: bool) -> usize {
    let push = |doc: &mut Value, key: &str, v: Value| -> usize {
        if doc.get(key).is_none() {
            doc[key] = json!([]);
        }
        let a = doc[key].as_array_mut().unwrap();
        a.push(v);
        a.len() - 1
    };
    let image = push(doc, "images", json!({"uri": data_uri("image/png", png)}));
    let sampler = push(
        doc,
        "samplers",
        json!({"magFilter": if nearest { 9728 } else { 9729 }, "minFilter": 9729}),
    );
    push(
        doc,
        "textures",
        json!({"source": image, "sampler": sampler}),
    )
}

/// Gives mesh `mesh` of a `gltf::document` the texture coordinates `uvs`,
/// one per vertex in its triangle order, as TEXCOORD_0 in a buffer of
/// their own.
pub fn add_uvs(doc: &mut Value, mesh: usize, uvs: &[[f32; 2]]) {
    let bytes: Vec<u8> = uvs.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
    let buffer = crate::gltf::add_buffer(doc, &bytes);
    let views = doc["bufferViews"].as_array_mut().unwrap();
    views.push(json!({"buffer": buffer, "byteOffset": 0, "byteLength": bytes.len()}));
    let view = views.len() - 1;
    let accessors = doc["accessors"].as_array_mut().unwrap();
    accessors.push(
        json!({"bufferView": view, "componentType": 5126, "count": uvs.len(), "type": "VEC2"}),
    );
    let accessor = accessors.len() - 1;
    doc["meshes"][mesh]["primitives"][0]["attributes"]["TEXCOORD_0"] = json!(accessor);
}
