//! Materials and textures the other tests leave out: textured base colour
//! and emission in every integrator, and glossy (rough GGX) surfaces in
//! the photon integrators against the path tracer.

use serde_json::json;
use sppm_tests::gltf::{Mesh, document, facing_quad, inward_box, write};
use sppm_tests::image::{Rgb, mae};
use sppm_tests::procs;
use sppm_tests::texture::{add_texture, add_uvs, png, srgb_to_linear};

/// Texture coordinates for a triangle soup of quads (two triangles each,
/// a-b-c and a-c-d as `gltf::quad` makes them): a at (0, 1), b (1, 1),
/// c (1, 0), d (0, 0), so that a quad seen with a bottom-left and c
/// top-right has the image's top row at its top.
fn quad_uvs(quads: usize) -> Vec<[f32; 2]> {
    let (a, b, c, d) = ([0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]);
    (0..quads).flat_map(|_| [a, b, c, a, c, d]).collect()
}

/// An emissive quad filling the view exactly, its emission a 4 x 4 texture
/// with every texel different, looked up nearest: at 32 x 32 each texel
/// covers 8 x 8 whole pixels, so each pixel is its texel's sRGB-decoded
/// value, exactly (emission seen directly has no noise). A texture read
/// upside down, mirrored, with a wrong texel or without the sRGB decoding
/// fails.
#[test]
fn an_emissive_texture_is_seen_where_its_coordinates_put_it() {
    let dir = procs::scratch("texture-emission");
    let half = 4.0 * 0.25f32.tan();
    let mut doc = document(
        &[Mesh {
            triangles: facing_quad(-4.0, half),
            material: json!({}),
        }],
        Some(([0.0, 0.0, 0.0], 0.5)),
    );
    let texels: Vec<[u8; 3]> = (0..16u8)
        .map(|i| [15 + 16 * i, 255 - 12 * i, if i % 2 == 0 { 40 } else { 200 }])
        .collect();
    let tex = add_texture(&mut doc, &png(4, 4, &texels), true);
    doc["materials"][0] = json!({
        "pbrMetallicRoughness": {"baseColorFactor": [0.0, 0.0, 0.0, 1.0], "metallicFactor": 0.0},
        "emissiveFactor": [1.0, 1.0, 1.0],
        "emissiveTexture": {"index": tex}
    });
    add_uvs(&mut doc, 0, &quad_uvs(1));
    let scene = write(&dir, "checker.gltf", &doc);
    let out = dir.join("checker.exr");
    procs::render(
        &scene,
        &out,
        &[
            "--integrator",
            "pt",
            "--width",
            "32",
            "--height",
            "32",
            "--spp",
            "4",
        ],
    );
    let img = Rgb::read(&out);
    for y in 0..32 {
        for x in 0..32 {
            let t = texels[(y / 8) * 4 + x / 8];
            let p = img.at(x, y);
            for c in 0..3 {
                let want = srgb_to_linear(t[c]);
                assert!(
                    (p[c] as f64 - want).abs() < 1e-4 + 1e-4 * want,
                    "pixel ({x}, {y}) channel {c}: {} where texel ({}, {}) gives {want}",
                    p[c],
                    x / 8,
                    y / 8
                );
            }
        }
    }
}

/// The white furnace with its albedo and emission from textures: every
/// texel of the base colour is sRGB 230 (linear 0.7913), every texel of
/// the emission 255 (1.0), so the radiance everywhere is
/// 1 / (1 - 0.7913) = 4.791 (10.2 if the base colour were read as linear).
/// The path tracer, SPPM and pm (photons emitted from a textured emitter,
/// gathered off a textured surface) within 4 standard deviations of their
/// measured noise: pt's from its own pixels (independent), SPPM's 0.33% a
/// render as measured on the untextured furnace (tests/sppm.rs), pm's
/// 0.79% a render as measured on this scene (seeds 1 to 6; their mean was
/// 0.34% +- 0.32% under the answer).
#[test]
fn a_textured_furnace_is_le_over_one_minus_the_decoded_albedo() {
    let dir = procs::scratch("texture-furnace");
    let tris = inward_box(-1.0, 1.0);
    let mut doc = document(
        &[Mesh {
            triangles: tris.clone(),
            material: json!({}),
        }],
        Some(([0.0, 0.0, 0.0], 1.2)),
    );
    let albedo = add_texture(&mut doc, &png(2, 2, &[[230; 3]; 4]), false);
    let emission = add_texture(&mut doc, &png(2, 2, &[[255; 3]; 4]), false);
    doc["materials"][0] = json!({
        "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0,
            "baseColorTexture": {"index": albedo}},
        "emissiveFactor": [1.0, 1.0, 1.0],
        "emissiveTexture": {"index": emission},
        "extensions": {"KHR_materials_specular": {"specularFactor": 0.0}}
    });
    add_uvs(&mut doc, 0, &quad_uvs(tris.len() / 2));
    let scene = write(&dir, "furnace.gltf", &doc);
    let want = 1.0 / (1.0 - srgb_to_linear(230));
    let size = ["--width", "16", "--height", "16"];
    let cases: [(&str, Vec<&str>); 3] = [
        ("pt", vec!["--integrator", "pt", "--spp", "1024"]),
        (
            "sppm",
            vec![
                "--iterations",
                "48",
                "--photons-per-iteration",
                "65536",
                "--initial-radius",
                "0.1",
            ],
        ),
        (
            "pm",
            vec![
                "--integrator",
                "pm",
                "--global-photons",
                "100000",
                "--pm-max-radius",
                "0.3",
            ],
        ),
    ];
    for (name, args) in cases {
        let out = dir.join(format!("{name}.exr"));
        procs::render(&scene, &out, &[&size[..], &args[..]].concat());
        let img = Rgb::read(&out);
        let tol = match name {
            "pt" => {
                let v: Vec<f64> = img.data.iter().map(|p| p[0] as f64).collect();
                let m = v.iter().sum::<f64>() / v.len() as f64;
                let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
                4.0 * (var / v.len() as f64).sqrt()
            }
            "sppm" => 4.0 * 0.0033 * want,
            _ => 4.0 * 0.0079 * want,
        };
        for (c, m) in img.channel_means().into_iter().enumerate() {
            eprintln!("{name} channel {c}: mean {m:.4}, expected {want:.4} +- {tol:.4}");
            assert!(
                (m - want).abs() < tol,
                "{name} channel {c}: mean {m}, expected {want} +- {tol}"
            );
        }
    }
}

/// The cornell-box with glossy surfaces: floor, ceiling and back wall a
/// rough dielectric-coated white (metallic 0, roughness 0.3, the default
/// dielectric specular layer over the base colour), the mirror sphere a
/// rough copper-coloured metal (roughness 0.35). SPPM and pm against the
/// path tracer at 64 x 64, two seeds each: the mean absolute difference
/// of 8 x 8 block averages between the pair means. Measured on main at
/// 944e092 with seeds 41 to 46 in three pairs and 31-32: SPPM 0.00261,
/// 0.00181, 0.00204, 0.00190 (mean 0.00209, sd 0.00036), pm 0.00613,
/// 0.00612, 0.00464, 0.00615 (mean 0.00576, sd 0.00075; its noise at 2 spp
/// is some 3 x SPPM's); two path-traced pairs differ by 0.0010. Asked:
/// under the mean + 4 sd, 0.0035 and 0.0088. SPPM's images made 10% too
/// bright over the bottom quarter (the floor) measured 0.0039-0.0050, so
/// that fails; pm's bound lets errors of that size through.
#[test]
fn glossy_surfaces_agree_between_the_photon_integrators_and_the_path_tracer() {
    let dir = procs::scratch("glossy");
    std::fs::copy(
        procs::repo().join("scenes/cornell-box/scene.bin"),
        dir.join("scene.bin"),
    )
    .unwrap();
    let mut doc: serde_json::Value =
        serde_json::from_slice(&std::fs::read(procs::cornell()).unwrap()).unwrap();
    doc["materials"][0] = json!({"name": "coated white",
        "pbrMetallicRoughness": {"baseColorFactor": [0.75, 0.75, 0.75, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.3}});
    doc["materials"][4] = json!({"name": "rough copper",
        "pbrMetallicRoughness": {"baseColorFactor": [0.95, 0.64, 0.54, 1.0], "metallicFactor": 1.0, "roughnessFactor": 0.35}});
    let scene = write(&dir, "glossy.gltf", &doc);
    let size = ["--width", "64", "--height", "64"];
    let pair = |name: &str, args: &[&str]| -> [Rgb; 2] {
        ["31", "32"].map(|seed| {
            let out = dir.join(format!("{name}-{seed}.exr"));
            procs::render(&scene, &out, &[&size[..], args, &["--seed", seed]].concat());
            Rgb::read(&out)
        })
    };
    let pt = pair("pt", &["--integrator", "pt", "--spp", "1024"]);
    let sppm = pair("sppm", &["--iterations", "128"]);
    let pm = pair("pm", &["--integrator", "pm", "--spp", "2"]);
    let blocks = |x: &[Rgb; 2]| x[0].average(&x[1]).block_average(8);
    let (s, p) = (
        mae(&blocks(&sppm), &blocks(&pt)),
        mae(&blocks(&pm), &blocks(&pt)),
    );
    let mean = |x: &[Rgb; 2]| x[0].average(&x[1]).channel_means();
    eprintln!(
        "block mean absolute difference from pt: sppm {s:.5}, pm {p:.5}; means pt {:?} sppm {:?} pm {:?}",
        mean(&pt),
        mean(&sppm),
        mean(&pm)
    );
    assert!(s < 0.0035, "sppm differs from pt by {s}");
    assert!(p < 0.0088, "pm differs from pt by {p}");
}
