//! Photon mapping against analytic answers: the white furnace with final
//! gathering, with the irradiance cache and with direct visualisation;
//! and the photon pass's independence from how it is split.

use super::cache::{self, LEVELS, RecordSet};
use super::*;
use crate::integrators::Tile;
use crate::integrators::pt::PtSettings;
use crate::integrators::pt::tests::scene_from_json;
use crate::scene::Scene;

fn maps_of(scene: &Scene, photons: u64, seed: u64, indirect: bool) -> Maps {
    let b = trace_map_batch(scene, seed, 0, 0, photons as u32, true);
    let mut global = b.direct.clone();
    global.extend(&b.caustic);
    global.extend(&b.indirect);
    Maps {
        global: PhotonMap::build(global, photons).unwrap(),
        caustic: PhotonMap::build(b.caustic, photons).unwrap(),
        indirect: indirect.then(|| PhotonMap::build(b.indirect, photons).unwrap()),
    }
}

fn mean(rgb: &[f32]) -> f64 {
    rgb.iter().map(|&v| v as f64).sum::<f64>() / rgb.len() as f64
}

fn whole(s: &PmSettings) -> Tile {
    Tile {
        x0: 0,
        y0: 0,
        x1: s.camera.width,
        y1: s.camera.height,
    }
}

/// Le = 1, albedo 0.8 everywhere: every pixel sees 5. Le (1) and direct
/// light (0.8) come from next-event estimation, the rest (3.2) from final
/// gathering of the global map. The k-nearest estimate is unbiased on the
/// faces (the photon density is uniform) but not at the box's edges,
/// where part of a disc lies off the face: the image mean is checked
/// within the 2% the issue asks, and the estimate of the bias is printed.
#[test]
fn white_furnace_with_final_gathering() {
    let scene = scene_from_json("furnace.gltf", &sppm_tests::gltf::furnace(0.8, 1.0));
    let maps = maps_of(&scene, 200_000, 3, true);
    assert!(maps.caustic.is_empty(), "a furnace has no specular surface");
    let s = PmSettings {
        camera: PtSettings {
            width: 16,
            height: 16,
            spp: 2,
            seed: 5,
            ..Default::default()
        },
        k: 100,
        max_radius: 0.5,
        final_gather: 64,
        ..Default::default()
    };
    let (rgb, dropped) = render_tile(&scene, &maps, None, &s, whole(&s));
    assert_eq!(dropped, 0);
    let m = mean(&rgb);
    println!("final gathering: mean {m:.4} (expected 5)");
    assert!((m / 5.0 - 1.0).abs() < 0.02, "mean {m}");

    // Direct visualisation: the indirect photons in place of the gather.
    let direct = PmSettings { direct: true, ..s };
    let (rgb, _) = render_tile(&scene, &maps, None, &direct, whole(&s));
    let m = mean(&rgb);
    println!("direct visualisation: mean {m:.4}");
    assert!((m / 5.0 - 1.0).abs() < 0.02, "mean {m}");

    // The terms add up to the whole, sample by sample.
    let parts: f64 = [Term::Direct, Term::Caustic, Term::Indirect]
        .iter()
        .map(|&term| {
            mean(&render_tile(&scene, &maps, None, &PmSettings { term, ..s }, whole(&s)).0)
        })
        .sum();
    let all = mean(&render_tile(&scene, &maps, None, &s, whole(&s)).0);
    assert!((parts - all).abs() < 1e-4 * all, "{parts} vs {all}");
}

/// The irradiance cache in the furnace: records made level by level, then
/// the image from them within 2% of 5, and most samples served by records.
#[test]
fn white_furnace_with_the_irradiance_cache() {
    let scene = scene_from_json("furnace.gltf", &sppm_tests::gltf::furnace(0.8, 1.0));
    let maps = maps_of(&scene, 100_000, 4, false);
    let s = PmSettings {
        camera: PtSettings {
            width: 32,
            height: 32,
            spp: 1,
            seed: 6,
            ..Default::default()
        },
        k: 100,
        max_radius: 0.5,
        final_gather: 128,
        cache: Some(0.3),
        ..Default::default()
    };
    let mut set = RecordSet::new(Vec::new(), 0.3);
    let mut per_level = Vec::new();
    for level in 0..LEVELS {
        let new = cache::level_records(&scene, &maps, &s, &set, whole(&s), level);
        per_level.push(new.len());
        let mut all = set.records.clone();
        all.extend(new);
        set = RecordSet::new(all, 0.3);
    }
    println!("records per level: {per_level:?}");
    assert!(per_level[0] > 0);
    assert!(set.records.len() < (s.camera.width * s.camera.height) as usize / 2);
    let (rgb, _) = render_tile(&scene, &maps, Some(&set), &s, whole(&s));
    let m = mean(&rgb);
    println!(
        "irradiance cache: mean {m:.4} from {} records",
        set.records.len()
    );
    assert!((m / 5.0 - 1.0).abs() < 0.02, "mean {m}");
}

/// Photon k depends on (seed, k) only: one batch or two give the same
/// photons, and a caustic-only batch the same caustic photons.
#[test]
fn batches_split_anywhere_give_the_same_photons() {
    let doc = sppm_tests::gltf::furnace(0.5, 1.0);
    let scene = scene_from_json("furnace.gltf", &doc);
    let one = trace_map_batch(&scene, 9, 0, 0, 3000, true);
    let a = trace_map_batch(&scene, 9, 0, 0, 1234, true);
    let b = trace_map_batch(&scene, 9, 0, 1234, 3000 - 1234, true);
    let mut two = a.clone();
    two.direct.extend(b.direct);
    two.caustic.extend(b.caustic);
    two.indirect.extend(b.indirect);
    assert_eq!(one, two);
    assert!(!one.direct.is_empty() && !one.indirect.is_empty());
    let caustic_only = trace_map_batch(&scene, 9, 0, 0, 3000, false);
    assert_eq!(caustic_only.caustic, one.caustic);
    assert!(caustic_only.direct.is_empty() && caustic_only.indirect.is_empty());
}
