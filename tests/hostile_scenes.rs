//! Scenes as a hostile author (or a broken exporter) writes them: each is
//! refused with one line naming the file and what is wrong; nothing is
//! read outside the scene's folder, nothing panics, nothing hangs.

use serde_json::{Value, json};
use sppm_tests::gltf::write;
use sppm_tests::procs;
use sppm_tests::refusal::{assert_clear_error, triangle_scene};
use std::path::Path;

/// The triangle scene with its buffer (36 bytes of vertices) in a file
/// named by `uri`.
fn buffer_at(dir: &Path, name: &str, uri: &str) -> std::path::PathBuf {
    let mut doc = triangle_scene();
    doc["buffers"][0]["uri"] = json!(uri);
    write(dir, name, &doc)
}

/// A buffer or image URI that leads out of the scene's folder, by `..`
/// (plain or percent-encoded), an absolute path, a scheme or a symbolic
/// link, or to a device or a FIFO, is refused before it is read. A secret
/// of the right size waits outside, so that a loader that read it would
/// render.
#[test]
fn a_scene_reads_nothing_outside_its_folder() {
    let root = procs::scratch("hostile-uris");
    let dir = root.join("scene");
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    let secret = root.join("secret.bin");
    std::fs::write(&secret, [0u8; 36]).unwrap();
    let absolute = secret.to_str().unwrap().to_string();
    for (name, uri, says) in [
        (
            "up.gltf",
            "../secret.bin",
            "climbs out of the scene's folder",
        ),
        (
            "encoded.gltf",
            "%2e%2e/secret.bin",
            "climbs out of the scene's folder",
        ),
        (
            "deep.gltf",
            "sub/../../secret.bin",
            "climbs out of the scene's folder",
        ),
        ("device.gltf", "../../../../../../dev/zero", "climbs out"),
        ("absolute.gltf", absolute.as_str(), "is not a relative path"),
        (
            "scheme.gltf",
            "file:///etc/hostname",
            "has the scheme \"file\"",
        ),
        ("folder.gltf", "sub", "is not a regular file"),
    ] {
        assert_clear_error(&buffer_at(&dir, name, uri), says);
    }
    // Symbolic links inside the folder, to the secret and to a device.
    std::os::unix::fs::symlink(&secret, dir.join("link.bin")).unwrap();
    std::os::unix::fs::symlink("/dev/zero", dir.join("zero.bin")).unwrap();
    for (name, uri) in [("link.gltf", "link.bin"), ("zero.gltf", "zero.bin")] {
        assert_clear_error(
            &buffer_at(&dir, name, uri),
            "leads out of the scene's folder",
        );
    }
    // A FIFO in the folder: opened, it would wait for a writer for ever.
    let fifo = dir.join("fifo.bin");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    assert_clear_error(
        &buffer_at(&dir, "fifo.gltf", "fifo.bin"),
        "is not a regular file",
    );
    // An image's URI is held to the same.
    let mut doc = triangle_scene();
    doc["images"] = json!([{"uri": "../secret.bin"}]);
    assert_clear_error(&write(&dir, "image.gltf", &doc), "image URI");
}

/// Images the gltf crate's accessors would panic on (before, the
/// coordinator exited 101 in `image.source()`).
#[test]
fn images_without_a_source_are_refused() {
    let dir = procs::scratch("hostile-images");
    let cases: [(&str, Value); 3] = [
        ("empty.gltf", json!([{}])),
        ("no-mime.gltf", json!([{"bufferView": 0}])),
        (
            "no-view.gltf",
            json!([{"bufferView": 7, "mimeType": "image/png"}]),
        ),
    ];
    for (name, images) in cases {
        let mut doc = triangle_scene();
        doc["images"] = images;
        assert_clear_error(&write(&dir, name, &doc), "images");
    }
}

/// Node hierarchies that are not trees: a node its own child (it
/// overflowed the worker's stack), a DAG of shared children (walked 2^48
/// times), a node with two parents, a root that is a child, a chain past
/// the depth the walk takes.
#[test]
fn node_hierarchies_that_are_not_trees_are_refused() {
    let dir = procs::scratch("hostile-nodes");
    let with_nodes = |name: &str, extra: Vec<Value>, roots: Vec<usize>| {
        let mut doc = triangle_scene();
        let nodes = doc["nodes"].as_array_mut().unwrap();
        nodes.extend(extra);
        doc["scenes"][0]["nodes"] = json!(roots);
        write(&dir, name, &doc)
    };
    // Nodes 0 (the mesh) and 1 (the camera) exist; more from 2 on.
    let own_child = with_nodes(
        "own-child.gltf",
        vec![json!({"children": [2]})],
        vec![0, 1, 2],
    );
    assert_clear_error(
        &own_child,
        "scene 0 lists it as a root, but it is a child of node 2",
    );
    let dag: Vec<Value> = (2..50)
        .map(|i| {
            if i < 49 {
                json!({"children": [i + 1, i + 1]})
            } else {
                json!({})
            }
        })
        .collect();
    assert_clear_error(
        &with_nodes("dag.gltf", dag, vec![0, 1, 2]),
        "glTF nodes form trees",
    );
    let two_parents = vec![
        json!({"children": [4]}),
        json!({"children": [4]}),
        json!({}),
    ];
    assert_clear_error(
        &with_nodes("two-parents.gltf", two_parents, vec![0, 1, 2, 3]),
        "it is a child of node 2 and of node 3",
    );
    let cycle = vec![json!({"children": [3]}), json!({"children": [2]})];
    assert_clear_error(&with_nodes("cycle.gltf", cycle, vec![0, 1, 2]), "node 2");
    let twice = with_nodes("twice.gltf", vec![], vec![0, 1, 0]);
    assert_clear_error(&twice, "scene 0 lists it twice");
    let chain: Vec<Value> = (2..400)
        .map(|i| {
            if i < 399 {
                json!({"children": [i + 1]})
            } else {
                json!({})
            }
        })
        .collect();
    assert_clear_error(
        &with_nodes("deep.gltf", chain, vec![0, 1, 2]),
        "more than 256",
    );
}

/// Accessors that tripped an assert in the gltf crate (a byteStride
/// shorter than the element) or allocated 48 GB and aborted the worker
/// (a sparse accessor of 4e9 elements without a bufferView).
#[test]
fn accessors_that_would_panic_or_exhaust_memory_are_refused() {
    let dir = procs::scratch("hostile-accessors");
    let mut doc = triangle_scene();
    doc["bufferViews"][0]["byteStride"] = json!(4);
    assert_clear_error(
        &write(&dir, "stride.gltf", &doc),
        "byteStride 4 is shorter than its element (12 bytes)",
    );
    let mut doc = triangle_scene();
    let acc = &mut doc["accessors"][0];
    acc.as_object_mut().unwrap().remove("bufferView");
    acc["count"] = json!(4_000_000_000u64);
    acc["sparse"] = json!({
        "count": 1,
        "indices": {"bufferView": 0, "componentType": 5125},
        "values": {"bufferView": 0}
    });
    assert_clear_error(
        &write(&dir, "sparse.gltf", &doc),
        "4000000000 elements of 12 bytes",
    );
}

/// The triangle's POSITION accessor with a sparse override: `indices` as
/// unsigned bytes, each moving a vertex to (0.5, 0.5, -3), in a buffer of
/// their own.
fn sparse_positions(indices: &[u8]) -> Value {
    let mut doc = triangle_scene();
    let mut bytes = indices.to_vec();
    bytes.resize(4, 0);
    for _ in indices {
        for v in [0.5f32, 0.5, -3.0] {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    let buffer = sppm_tests::gltf::add_buffer(&mut doc, &bytes);
    let views = doc["bufferViews"].as_array_mut().unwrap();
    views.push(json!({"buffer": buffer, "byteOffset": 0, "byteLength": 4}));
    views.push(json!({"buffer": buffer, "byteOffset": 4, "byteLength": bytes.len() - 4}));
    let n = views.len();
    doc["accessors"][0]["sparse"] = json!({
        "count": indices.len(),
        "indices": {"bufferView": n - 2, "componentType": 5121},
        "values": {"bufferView": n - 1}
    });
    doc
}

/// glTF 2.0 (3.6.2.3) asks sparse indices strictly increasing and below
/// the accessor's count; the gltf crate's reader dropped the others and
/// the scene rendered with exit 0. Refused by name (the accessor, the
/// index); a well-formed override still renders.
#[test]
fn sparse_indices_out_of_range_or_order_are_refused() {
    let dir = procs::scratch("hostile-sparse");
    assert_clear_error(
        &write(&dir, "past.gltf", &sparse_positions(&[1, 3])),
        "POSITION accessor 0: sparse index 3 (entry 1) is not below its count 3",
    );
    assert_clear_error(
        &write(&dir, "order.gltf", &sparse_positions(&[2, 1])),
        "POSITION accessor 0: sparse index 1 (entry 1) follows 2",
    );
    assert_clear_error(
        &write(&dir, "twice.gltf", &sparse_positions(&[1, 1])),
        "sparse index 1 (entry 1) follows 1",
    );
    let good = write(&dir, "good.gltf", &sparse_positions(&[1]));
    let (ok, err) = sppm_tests::refusal::run(&good, &dir.join("good.exr"), &[]);
    assert!(ok, "a well-formed sparse accessor was refused: {err}");
}

/// A POSITION attribute naming an accessor that does not exist panicked
/// inside the gltf crate's own validation (found by the fuzz target
/// `gltf_loader` in its first 20 s): refused by name before it.
#[test]
fn a_position_accessor_that_does_not_exist_is_refused() {
    let dir = procs::scratch("hostile-position");
    let mut doc = triangle_scene();
    doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(7);
    assert_clear_error(
        &write(&dir, "position.gltf", &doc),
        "meshes[0].primitives[0].attributes.POSITION: accessor 7 does not exist",
    );
}

/// Accessors of a kind the gltf crate's readers do not expect reach its
/// `unreachable!()`: an index accessor of float vectors (found by the fuzz
/// target `gltf_loader` in its first three minutes). Refused by name.
#[test]
fn accessors_of_the_wrong_kind_are_refused() {
    let dir = procs::scratch("hostile-kind");
    let mut doc = triangle_scene();
    doc["meshes"][0]["primitives"][0]["indices"] = json!(0);
    assert_clear_error(
        &write(&dir, "float-indices.gltf", &doc),
        "index accessor 0: Vec3 F32 (must be Scalar of [U8, U16, U32])",
    );
}

/// A PNG that is a header alone: 8 bytes of signature, an IHDR chunk of
/// `width` x `height` 8-bit grey, an IDAT of two bytes, and IEND.
fn png_header(width: u32, height: u32) -> Vec<u8> {
    fn crc(bytes: &[u8]) -> u32 {
        let mut c = !0u32;
        for &b in bytes {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 == 1 {
                    0xedb8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }
    let chunk = |kind: &[u8], data: &[u8]| {
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        let mut out = (data.len() as u32).to_be_bytes().to_vec();
        out.extend_from_slice(&body);
        out.extend_from_slice(&crc(&body).to_be_bytes());
        out
    };
    let mut ihdr = width.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&height.to_be_bytes());
    ihdr.extend_from_slice(&[8, 0, 0, 0, 0]);
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    png.extend(chunk(b"IHDR", &ihdr));
    // The start of a zlib stream: the header is read up to the first IDAT.
    png.extend(chunk(b"IDAT", &[0x78, 0x9c]));
    png.extend(chunk(b"IEND", &[]));
    png
}

/// The triangle scene whose material takes `png` as its base colour,
/// metallic-roughness and emissive textures, each from an image of its
/// own (the same bytes three times).
fn textured_thrice(png: &[u8]) -> Value {
    let mut doc = triangle_scene();
    let t: Vec<usize> = (0..3)
        .map(|_| sppm_tests::texture::add_texture(&mut doc, png, true))
        .collect();
    let m = &mut doc["materials"][0];
    m["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": t[0]});
    m["pbrMetallicRoughness"]["metallicRoughnessTexture"] = json!({"index": t[1]});
    m["emissiveTexture"] = json!({"index": t[2]});
    doc
}

/// Images are held to a budget of 2^28 decoded texels a scene, checked
/// from each image's header before it is decoded; the same bytes named by
/// several images are decoded once. Before, one 262 KB PNG named by four
/// images kept 1 GB resident in the worker.
#[test]
fn images_are_decoded_once_within_the_texel_budget() {
    let dir = procs::scratch("hostile-texels");
    // 20000 x 20000 is past the budget: refused from its header alone.
    assert_clear_error(
        &write(
            &dir,
            "huge.gltf",
            &textured_thrice(&png_header(20000, 20000)),
        ),
        "20000 x 20000 texels would bring the scene's images to 400000000",
    );
    // 16384 x 8192 (2^27 texels) three times over is past the budget
    // unless decoded once.
    let grey = image::GrayImage::new(16384, 8192);
    let mut png = Vec::new();
    grey.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    let scene = write(&dir, "thrice.gltf", &textured_thrice(&png));
    let (ok, err) = sppm_tests::refusal::run(&scene, &dir.join("thrice.exr"), &[]);
    assert!(ok, "the scene did not render: {err}");
}
