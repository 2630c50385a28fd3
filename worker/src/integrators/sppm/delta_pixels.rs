//! Over how many rays each pixel averages its direct light's delta-chain
//! part ([`chain_paths`]: `edge_paths` at a light's edge, `specular_paths`
//! where a mirror or glass is seen first or a light straight, else 1),
//! kept across iterations: the test is a fixed function of the scene, the
//! image size, the lens and the pixel, so a render traces its test rays
//! once rather than once an iteration (the centre ray alone was 53 ms of a
//! core at 512 x 512, some 4% of a default iteration on cornell-box).

use super::IterationSettings;
use super::camera::chain_paths;
use crate::scene::Scene;
use crate::scene::camera::Lens;
use rayon::prelude::*;
use std::ops::Range;
use std::sync::{Arc, Weak};

/// The last mask made, and what it was made for. The scene is held weakly
/// and compared by address: a `Weak` keeps the allocation, so the address
/// cannot be another scene's while it is held. The worker asks with the
/// scene at rest, not the one moved to an iteration's shutter time (a new
/// `Arc` every iteration): the test need only be a fixed function of the
/// pixel.
#[derive(Default)]
pub struct DeltaPixels {
    kept: Option<(Key, Arc<[u16]>)>,
}

struct Key {
    scene: Weak<Scene>,
    size: (u32, u32),
    lens: Lens,
    rows: Range<u32>,
}

impl DeltaPixels {
    /// The rays of each pixel of `rows` (row-major, `s.width` a row) for
    /// this pass, or `None` where no pixel gives more rays (one specular
    /// and one edge path, or no mirror, glass or emitter in the scene).
    pub fn of(
        &mut self,
        scene: &Arc<Scene>,
        s: &IterationSettings,
        rows: Range<u32>,
    ) -> Option<Arc<[u16]>> {
        if !splits(scene, s) {
            return None;
        }
        let key = Key {
            scene: Arc::downgrade(scene),
            size: (s.width, s.height),
            lens: s.lens,
            rows,
        };
        if let Some((k, mask)) = &self.kept
            && Weak::ptr_eq(&k.scene, &key.scene)
            && (k.size, k.lens, &k.rows) == (key.size, key.lens, &key.rows)
        {
            return Some(mask.clone());
        }
        let mask = mask(scene, s, key.rows.clone());
        self.kept = Some((key, mask.clone()));
        Some(mask)
    }
}

/// Whether any pixel can give more rays: only a scene with a mirror, glass
/// or an emissive surface, and only with more than one specular or edge
/// path.
pub(super) fn splits(scene: &Scene, s: &IterationSettings) -> bool {
    s.specular_paths.max(s.edge_paths) > 1
        && scene
            .materials
            .iter()
            .any(|m| m.kind.is_delta() || m.is_emissive())
}

/// [`chain_paths`] for every pixel of `rows`, row-major (at most
/// `MAX_SPECULAR_PATHS`, 256, so a `u16` holds it).
pub(super) fn mask(scene: &Scene, s: &IterationSettings, rows: Range<u32>) -> Arc<[u16]> {
    let rows: Vec<Vec<u16>> = rows
        .into_par_iter()
        .map(|y| {
            (0..s.width)
                .map(|x| chain_paths(scene, s, y * s.width + x) as u16)
                .collect()
        })
        .collect();
    rows.concat().into()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrators::pt::tests::cornell;
    use crate::integrators::sppm::{camera_pass_masked, camera_pass_rows};

    /// The kept mask is the test's answer, pixel by pixel; it is kept for
    /// the same scene, size, lens and rows, and made again when any of
    /// them changes; and a camera pass given it is the same bits as one
    /// that traces the test itself (cornell-box: a mirror and a glass
    /// sphere, 8 specular paths).
    #[test]
    fn the_kept_mask_is_the_tests_answer_and_changes_nothing() {
        let scene = Arc::new(cornell());
        let s = IterationSettings {
            width: 48,
            height: 40,
            seed: 7,
            specular_paths: 8,
            edge_paths: 32,
            ..Default::default()
        };
        let mut kept = DeltaPixels::default();
        let rows = 5..31;
        let mask = kept
            .of(&scene, &s, rows.clone())
            .expect("the scene has glass");
        assert_eq!(mask.len(), rows.len() * 48);
        let (mut seen, mut edges) = (0, 0);
        for (i, &m) in mask.iter().enumerate() {
            let pixel = rows.start * 48 + i as u32;
            assert_eq!(m as u32, chain_paths(&scene, &s, pixel), "pixel {pixel}");
            seen += (m == 8) as u32;
            edges += (m == 32) as u32;
        }
        assert!(seen > 20, "{seen} pixels see a mirror or glass");
        assert!(edges > 5, "{edges} pixels at a light's edge");
        let again = kept.of(&scene, &s, rows.clone()).unwrap();
        assert!(Arc::ptr_eq(&mask, &again), "made again for the same pass");
        let other_rows = kept.of(&scene, &s, 0..40).unwrap();
        assert_eq!(other_rows.len(), 40 * 48);
        let lens = IterationSettings {
            lens: Lens::checked(Some(0.05), Some(4.0)).unwrap(),
            ..s
        };
        let a = kept.of(&scene, &lens, 0..40).unwrap();
        assert!(!Arc::ptr_eq(&a, &other_rows), "kept across a lens change");
        let copy = Arc::new(cornell());
        let b = kept.of(&copy, &lens, 0..40).unwrap();
        assert!(!Arc::ptr_eq(&a, &b), "kept across scenes");

        for (iteration, ld_rows, point_rows) in [(0, 5..31, 0..40), (3, 0..40, 12..20)] {
            let mask = kept.of(&scene, &s, ld_rows.clone());
            let given = camera_pass_masked(
                &scene,
                &s,
                (iteration, iteration),
                ld_rows.clone(),
                point_rows.clone(),
                mask.as_deref(),
            );
            let traced = camera_pass_rows(&scene, &s, (iteration, iteration), ld_rows, point_rows);
            let bits = |ld: &[f32]| ld.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&given.1), bits(&traced.1));
            assert_eq!(given.0.len(), traced.0.len());
            for (p, q) in given.0.iter().zip(&traced.0) {
                assert_eq!(p.p.to_array(), q.p.to_array());
                assert_eq!(p.beta.to_array(), q.beta.to_array());
            }
        }
    }

    /// No mask where no pixel gives more rays.
    #[test]
    fn no_mask_for_one_path() {
        let scene = Arc::new(cornell());
        let s = IterationSettings {
            width: 8,
            height: 8,
            specular_paths: 1,
            ..Default::default()
        };
        assert!(DeltaPixels::default().of(&scene, &s, 0..8).is_none());
    }
}
