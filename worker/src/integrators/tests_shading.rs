//! Shading normals (NORMAL) against analytic answers: a smooth sphere under
//! a distant light is Lambert's cosine of the sphere's true normal, and a
//! furnace of smooth normals is still Le / (1 - albedo), for the path
//! tracer and for SPPM's passes.

use super::pt::tests::scene_from_json;
use super::pt::{PtSettings, pixel_sample};
use super::sppm::IterationSettings;
use super::sppm::tests::{mean_se, one_iteration};
use glam::{DVec3, Vec2, Vec3};
use serde_json::json;
use sppm_tests::gltf::{Mesh, add_normals, add_punctual_light, document, lambert, uv_sphere};

const ALBEDO: f32 = 0.8;
/// The directional light's irradiance, and where its light comes from
/// (its node turned 40 degrees about +y: it travels along -z turned).
const E: f32 = 2.0;
fn towards_light() -> Vec3 {
    let a = 40f32.to_radians();
    Vec3::new(a.sin(), 0.0, a.cos())
}

/// A sphere of radius 1 at the origin, of `segments` and `segments / 2`
/// rings (32: 11.25 degree facets), seen from z = 4, lit by the light
/// above; with its vertex normals when `smooth`.
fn lit_sphere(smooth: bool, segments: u32) -> serde_json::Value {
    let (tris, normals) = uv_sphere([0.0; 3], 1.0, segments, segments / 2, false);
    let mut doc = document(
        &[Mesh {
            triangles: tris,
            material: lambert([ALBEDO; 3], [0.0; 3]),
        }],
        Some(([0.0, 0.0, 4.0], 0.6)),
    );
    if smooth {
        add_normals(&mut doc, 0, &normals);
    }
    let h = 20f32.to_radians();
    add_punctual_light(
        &mut doc,
        json!({"type": "directional", "intensity": E}),
        [0.0, 0.0, 0.0],
        [0.0, h.sin(), 0.0, h.cos()],
    );
    doc
}

/// Relative RMS difference of the path tracer's image of [`lit_sphere`]
/// from Lambert's law on the true sphere, over the pixels whose 4 x 4
/// sub-pixel rays all meet the sphere, face the camera by more than 0.3
/// (away from the silhouette, where the mesh's outline is not the
/// sphere's) and the light by a cosine in `band`; and how many pixels
/// that is.
fn lambert_error(smooth: bool, segments: u32, band: (f32, f32)) -> (f64, usize) {
    let scene = scene_from_json("sphere.gltf", &lit_sphere(smooth, segments));
    let s = PtSettings {
        width: 48,
        height: 48,
        spp: 64,
        seed: 3,
        max_depth: 0,
        lens: Default::default(),
    };
    let l = towards_light();
    let (mut sq, mut kept) = (0f64, 0usize);
    for py in 0..s.height {
        for px in 0..s.width {
            let mut want = 0f64;
            let mut inside = true;
            for k in 0..16 {
                let (x, y) = (
                    px as f32 + (k % 4) as f32 / 4.0 + 0.125,
                    py as f32 + (k / 4) as f32 / 4.0 + 0.125,
                );
                let (o, d) = scene.camera.ray(x, y, s.width, s.height, Vec2::ZERO);
                // The ray against the unit sphere: |o + t d| = 1.
                let b = o.dot(d);
                let disc = b * b - (o.length_squared() - 1.0);
                if disc <= 0.0 {
                    inside = false;
                    break;
                }
                let n = (o + (-b - disc.sqrt()) * d).normalize();
                let cos_l = n.dot(l);
                if n.dot(-d) < 0.3 || cos_l < band.0 || cos_l > band.1 {
                    inside = false;
                    break;
                }
                want += (ALBEDO * E * cos_l) as f64 * std::f64::consts::FRAC_1_PI / 16.0;
            }
            if !inside {
                continue;
            }
            let mut sum = 0f64;
            for k in 0..s.spp {
                sum += pixel_sample(&scene, &s, px, py, k).x as f64;
            }
            let got = sum / s.spp as f64;
            sq += (got / want - 1.0).powi(2);
            kept += 1;
        }
    }
    ((sq / kept as f64).sqrt(), kept)
}

/// Measured: smooth 0.0073 (the noise of 64 jittered samples, whose
/// pixel spans a few percent of the cosine, and the 32-segment mesh), flat
/// 0.0502, over the same 952 pixels. The bound, 0.01, sits between: the
/// facets' steps fail it fivefold.
#[test]
fn a_smooth_sphere_under_a_distant_light_is_lambert() {
    let (smooth, kept) = lambert_error(true, 32, (0.25, 1.0));
    let (flat, kept_flat) = lambert_error(false, 32, (0.25, 1.0));
    eprintln!("relative RMS from Lambert over {kept} pixels: smooth {smooth:.4}, flat {flat:.4}");
    assert_eq!(kept, kept_flat);
    assert!(kept > 400, "too few pixels kept: {kept}");
    assert!(
        smooth < 0.01,
        "smooth sphere differs from Lambert by {smooth}"
    );
    assert!(flat > 0.02, "the flat sphere should not pass: {flat}");
}

/// The shadow terminator (`Scene::shadow_origin`, Hanika 2021): on the
/// sphere of [`lit_sphere`], every point the camera sees whose smooth
/// shading faces the light by a cosine under 0.3 casts its shadow ray. From
/// the facet itself, its neighbours hide the light from many of them (16
/// segments: 86 of 670; 32: 114 of 676), which cuts the smooth shading off
/// in facet-shaped steps; from the point lifted onto the smooth surface,
/// none. The flat sphere's shadow rays start where they did.
#[test]
fn shadow_rays_leave_from_the_smooth_surface() {
    use crate::geometry::offset_origin;
    for segments in [16, 32] {
        let l = towards_light();
        for smooth in [true, false] {
            let scene = scene_from_json("sphere.gltf", &lit_sphere(smooth, segments));
            let (mut near, mut hidden_lifted, mut hidden_flat) = (0, 0, 0);
            for py in 0..96 {
                for px in 0..96 {
                    let (o, d) =
                        scene
                            .camera
                            .ray(px as f32 + 0.5, py as f32 + 0.5, 96, 96, Vec2::ZERO);
                    let Some(hit) = scene.intersect(o, d, f32::INFINITY) else {
                        continue;
                    };
                    let sp = scene.surface(&hit);
                    let lifted = scene.shadow_origin(&sp, l);
                    if !smooth {
                        assert_eq!(lifted, sp.p, "a flat facet's shadow ray moved");
                        continue;
                    }
                    let c = sp.ns.dot(l);
                    if !(c > 0.0 && c < 0.3) {
                        continue;
                    }
                    near += 1;
                    let from = |p| offset_origin(p, sp.ng, l, sp.offset);
                    hidden_lifted += !scene.unoccluded(from(lifted), l, f32::INFINITY) as u32;
                    hidden_flat += !scene.unoccluded(from(sp.p), l, f32::INFINITY) as u32;
                }
            }
            if smooth {
                eprintln!(
                    "{segments} segments: of {near} points near the terminator, {hidden_flat} hidden from the facet, {hidden_lifted} lifted"
                );
                assert!(near > 500, "{segments} segments: {near} points");
                assert!(
                    hidden_flat > near / 20,
                    "{segments} segments: the facets hide only {hidden_flat}"
                );
                assert_eq!(
                    hidden_lifted, 0,
                    "{segments} segments: lifted shadow rays hidden"
                );
            }
        }
    }
}

/// The inside of a sphere of radius 1 (48 segments, 24 rings) with its
/// vertex normals, every face emitting 1 with `albedo`, seen from the
/// centre.
fn smooth_furnace(albedo: f32) -> crate::scene::Scene {
    let (tris, normals) = uv_sphere([0.0; 3], 1.0, 48, 24, true);
    let mut doc = document(
        &[Mesh {
            triangles: tris,
            material: lambert([albedo; 3], [1.0; 3]),
        }],
        Some(([0.0, 0.0, 0.0], 1.2)),
    );
    add_normals(&mut doc, 0, &normals);
    scene_from_json("smooth-furnace.gltf", &doc)
}

/// The path tracer in the smooth furnace: the image's mean within 0.5% of
/// Le / (1 - a), and not above it by more than 4 of its standard errors.
/// What the smooth normals cost there, and why the test is one-sided: a
/// path whose sampled direction is above the shading normal's horizon but
/// below the facet ends (no light through the wall), some tilt^2 / 4 of
/// them for a normal tilted from its facet's; with this mesh's tilts of
/// up to 3.75 degrees the image is 0.35% dark (seeds 5-8 at 2,048 samples
/// a pixel: -0.35, -0.19, -0.46, -0.38%, each +- 0.1%), where the same
/// sphere without its normals measured -0.11% and +0.05%.
#[test]
fn a_smooth_furnace_is_le_over_one_minus_albedo_for_the_path_tracer() {
    let albedo = 0.8f64;
    let scene = smooth_furnace(albedo as f32);
    let s = PtSettings {
        width: 16,
        height: 16,
        spp: 2048,
        seed: 5,
        max_depth: 0,
        lens: Default::default(),
    };
    let mut v = Vec::new();
    for py in 0..s.height {
        for px in 0..s.width {
            let mut sum = DVec3::ZERO;
            for k in 0..s.spp {
                sum += pixel_sample(&scene, &s, px, py, k).as_dvec3();
            }
            v.push(sum.x / s.spp as f64);
        }
    }
    let (m, se) = mean_se(&v);
    let want = 1.0 / (1.0 - albedo);
    eprintln!("smooth furnace, pt: {m} vs {want} (se {se})");
    assert!((m / want - 1.0).abs() < 0.005, "{m} vs {want}");
    assert!(m - want < 4.0 * se, "{m} vs {want} (se {se})");
    assert!(4.0 * se < 0.005 * want, "too noisy to test: se {se}");
}

/// SPPM's passes in the smooth furnace, as `sppm::tests::furnace_photon_pass`
/// forms them: Ld is Le (1 + a), the photons' radiance a^2 Le / (1 - a),
/// each within 4 of its standard errors, their sum within 0.5% of
/// Le / (1 - a). The photons scatter with the adjoint correction and
/// deposit with the shading cosine over their landing's geometric one
/// (`VisiblePoint::photon_weight`). Measured at seeds 13-16 (before the
/// sliver's photons, which moved seed 13's by 0.06%): photons by -0.12,
/// -0.01, -0.21 and -0.31% (standard errors 0.23-0.25%), the sum by
/// -0.25, +0.03, -0.13 and -0.22%. With the point's own facet's cosine in
/// place of the landing's the photons were +0.53, +1.13, +0.40, +0.33%,
/// which the 0.5% bound on the sum catches at two seeds of four.
#[test]
fn a_smooth_furnace_is_le_over_one_minus_albedo_for_sppm() {
    let albedo = 0.8f64;
    let scene = smooth_furnace(albedo as f32);
    let s = IterationSettings {
        width: 16,
        height: 16,
        seed: 13,
        ..Default::default()
    };
    let (ld, photons) = one_iteration(&scene, &s, 0.04, 1_000_000);
    let ld: Vec<f64> = ld.chunks_exact(3).map(|c| c[0] as f64).collect();
    let (m, se) = mean_se(&ld);
    let want = 1.0 + albedo;
    eprintln!("smooth furnace, sppm Ld: {m} vs {want} (se {se})");
    assert!((m - want).abs() < 4.0 * se, "Ld {m} vs {want} (se {se})");
    let ld_mean = m;

    let l: Vec<f64> = photons.iter().map(|c| c[0]).collect();
    let (m, se) = mean_se(&l);
    let want = albedo * albedo / (1.0 - albedo);
    eprintln!("smooth furnace, sppm photons: {m} vs {want} (se {se})");
    assert!((m - want).abs() < 4.0 * se, "{m} vs {want} (se {se})");
    assert!(4.0 * se < 0.03 * want, "too noisy to test: se {se}");
    let total = ld_mean + m;
    let le = 1.0 / (1.0 - albedo);
    assert!(
        (total / le - 1.0).abs() < 0.005,
        "Ld + photons {total} vs {le}"
    );
}

/// The frame: the shading normal on the side `wo` arrives from, or the
/// facet's where `wo` is below the shading horizon; sampled directions
/// that would cross the facet against the frame's word are refused.
#[test]
fn the_frame_falls_back_in_the_sliver_and_no_direction_crosses_the_facet() {
    use super::{leaves_as_sampled, shading_normal};
    use crate::bsdf::{Bsdf, Lambert};
    use crate::scene::SurfacePoint;
    let a = 30f32.to_radians();
    let sp = SurfacePoint {
        p: Vec3::ZERO,
        ng: Vec3::Z,
        ns: Vec3::new(a.sin(), 0.0, a.cos()),
        uv: [Vec2::ZERO; 2],
        tri: 0,
        b: [0.0; 2],
        offset: 0.0,
    };
    let lambert = Bsdf::Lambert(Lambert { albedo: Vec3::ONE });
    let up = Vec3::new(0.0, 0.0, 1.0);
    assert_eq!(shading_normal(&lambert, &sp, up, false), Some(sp.ns));
    // Above the facet, below the shading horizon (leaning away from ns).
    let sliver = Vec3::new(-0.9, 0.0, 0.2).normalize();
    assert!(sliver.dot(sp.ns) < 0.0 && sliver.dot(sp.ng) > 0.0);
    assert_eq!(shading_normal(&lambert, &sp, sliver, false), Some(sp.ng));
    // The back of a one-sided surface absorbs; a double-sided one flips both.
    assert_eq!(shading_normal(&lambert, &sp, -up, false), None);
    assert_eq!(shading_normal(&lambert, &sp, -up, true), Some(-sp.ns));
    // Reflection in the shading frame that goes under the facet.
    let under = Vec3::new(0.9, 0.0, -0.2).normalize();
    assert!(under.dot(sp.ns) > 0.0 && under.dot(sp.ng) < 0.0);
    assert!(!leaves_as_sampled(sp.ng, sp.ns, up, under));
    assert!(leaves_as_sampled(
        sp.ng,
        sp.ns,
        up,
        Vec3::new(0.3, 0.2, 0.9).normalize()
    ));
    // A flat frame never refuses.
    assert!(leaves_as_sampled(sp.ng, sp.ng, up, under));
}

/// NORMAL is read in world space (the inverse transpose: a node squashed
/// along x tilts a 45-degree normal towards x), and a NORMAL accessor of
/// the wrong count or type is refused by name.
#[test]
fn normals_are_read_in_world_space_and_bad_ones_refused() {
    use crate::scene::Scene;
    use sppm_proto::pb::SceneBundle;
    let tri = vec![[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]];
    let n = std::f32::consts::FRAC_1_SQRT_2;
    let mut doc = document(
        &[Mesh {
            triangles: tri,
            material: lambert([0.5; 3], [0.0; 3]),
        }],
        Some(([0.0, 0.0, 3.0], 0.8)),
    );
    add_normals(&mut doc, 0, &[[[n, 0.0, n]; 3]]);
    doc["nodes"][0]["scale"] = json!([0.5, 1.0, 1.0]);
    let scene = scene_from_json("normals.gltf", &doc);
    assert_eq!(scene.tri_ns.len(), 1);
    // (1/0.5, 0, 1) normalised.
    let want = Vec3::new(2.0, 0.0, 1.0).normalize();
    assert!(
        (scene.tri_ns[0][0] - want).length() < 1e-5,
        "{:?}",
        scene.tri_ns[0][0]
    );
    let load = |doc: &serde_json::Value| {
        let bundle = SceneBundle {
            main_name: "bad.gltf".into(),
            main: serde_json::to_vec(doc).unwrap().into(),
            files: vec![],
        };
        Scene::from_bundle(&bundle).err().map(|e| e.to_string())
    };
    let normal = doc["meshes"][0]["primitives"][0]["attributes"]["NORMAL"]
        .as_u64()
        .unwrap() as usize;
    let mut short = doc.clone();
    short["accessors"][normal]["count"] = json!(2);
    let e = load(&short).expect("a short NORMAL is refused");
    assert!(e.contains("NORMAL has 2 entries for 3 vertices"), "{e}");
    let mut bytes = doc.clone();
    bytes["accessors"][normal]["componentType"] = json!(5121);
    let e = load(&bytes).expect("a NORMAL of bytes is refused");
    assert!(e.contains("NORMAL accessor"), "{e}");
}
