//! The scenes a worker keeps loaded, named by their content hash: the
//! newest always, the older while they fit a count and a byte budget.

use crate::scene::Scene;
use std::collections::HashMap;
use std::sync::Arc;

/// Scenes kept loaded at once; the least recently loaded goes first.
pub const CACHE_SCENES: usize = 4;
/// Bytes the scenes kept loaded may hold together
/// ([`Scene::approx_bytes`]); the newest is kept whatever its size, the
/// older go first until the rest fits.
pub const CACHE_BYTES: usize = 4 << 30;

#[derive(Default)]
pub struct Cache {
    scenes: HashMap<[u8; 32], Arc<Scene>>,
    order: Vec<[u8; 32]>,
}

impl Cache {
    /// Keeps `scene` as the newest, then lets the oldest go while there
    /// are more than `max_scenes` or they hold more than `max_bytes`.
    pub fn insert(
        &mut self,
        hash: [u8; 32],
        scene: Arc<Scene>,
        max_scenes: usize,
        max_bytes: usize,
    ) {
        if self.scenes.insert(hash, scene).is_none() {
            self.order.push(hash);
        }
        let bytes = |c: &Cache| -> usize { c.scenes.values().map(|s| s.approx_bytes()).sum() };
        while self.order.len() > max_scenes.max(1)
            || (self.order.len() > 1 && bytes(self) > max_bytes)
        {
            let old = self.order.remove(0);
            self.scenes.remove(&old);
        }
    }
}

impl Cache {
    pub fn get(&self, hash: &[u8; 32]) -> Option<Arc<Scene>> {
        self.scenes.get(hash).cloned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cornell() -> Arc<Scene> {
        let p = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenes/cornell-box/scene.gltf"
        );
        Arc::new(Scene::open(std::path::Path::new(p)).unwrap())
    }

    #[test]
    fn the_oldest_scenes_go_past_the_count_or_the_bytes() {
        let s = cornell();
        let bytes = s.approx_bytes();
        // Its triangles (36 bytes each) and normals at least, with the BVH.
        assert!(bytes > s.tris.len() * 48, "{bytes}");
        let hash = |i: u8| [i; 32];
        let kept = |c: &Cache| {
            (0..8u8)
                .filter(|&i| c.get(&hash(i)).is_some())
                .collect::<Vec<_>>()
        };
        let mut c = Cache::default();
        for i in 0..6 {
            c.insert(hash(i), s.clone(), 4, usize::MAX);
        }
        assert_eq!(kept(&c), [2, 3, 4, 5]);
        // Room for two and a half: two stay.
        c.insert(hash(6), s.clone(), 4, bytes * 5 / 2);
        assert_eq!(kept(&c), [5, 6]);
        // The newest stays whatever its size.
        c.insert(hash(7), s.clone(), 4, 1);
        assert_eq!(kept(&c), [7]);
    }
}
