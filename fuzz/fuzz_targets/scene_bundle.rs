//! The coordinator's scene bundle (`SceneBundle::from_path`: the URIs, the
//! folder's bounds, the file budget) on any glTF text, written into a
//! folder of its own beside a buffer and an image it may name
//! (`buffer.bin`, `image.png`), and a file outside the folder it must not
//! reach (`../secret.bin`); what it bundles is then loaded by the worker.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sppm_proto::pb::SceneBundle;
use std::path::PathBuf;

/// This process's folders: `root/scene/` with the scene, `root/secret.bin`.
fn folder() -> &'static PathBuf {
    static DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(|| {
        let base = std::path::Path::new("/dev/shm")
            .exists()
            .then(|| PathBuf::from("/dev/shm"))
            .unwrap_or_else(std::env::temp_dir);
        let root = base.join(format!("sppm-fuzz-bundle-{}", std::process::id()));
        let scene = root.join("scene");
        std::fs::create_dir_all(&scene).unwrap();
        std::fs::write(root.join("secret.bin"), [0x5a; 64]).unwrap();
        let pattern: Vec<u8> = (0..4096u32).map(|i| (i * 37 % 251) as u8).collect();
        std::fs::write(scene.join("buffer.bin"), pattern).unwrap();
        // A 1 x 1 PNG.
        std::fs::write(scene.join("image.png"), PNG).unwrap();
        scene
    })
}

const PNG: &[u8] = &[
    0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a, 0x00, 0x00, 0x00, 0x0d, 0x49, 0x48, 0x44, 0x52,
    0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 0x01, 0x08, 0x02, 0x00, 0x00, 0x00, 0x90, 0x77, 0x53,
    0xde, 0x00, 0x00, 0x00, 0x0c, 0x49, 0x44, 0x41, 0x54, 0x08, 0xd7, 0x63, 0xf8, 0xcf, 0xc0, 0x00,
    0x00, 0x03, 0x01, 0x01, 0x00, 0x18, 0xdd, 0x8d, 0xb0, 0x00, 0x00, 0x00, 0x00, 0x49, 0x45, 0x4e,
    0x44, 0xae, 0x42, 0x60, 0x82,
];

fuzz_target!(|data: &[u8]| {
    let path = folder().join("scene.gltf");
    std::fs::write(&path, data).unwrap();
    if let Ok(bundle) = SceneBundle::from_path(&path) {
        // Nothing from outside the folder may be in it.
        assert!(
            bundle.files.iter().all(|f| f.data.as_ref() != [0x5a; 64]),
            "a file outside the scene's folder was bundled"
        );
        let _ = sppm_worker::scene::Scene::from_bundle(&bundle);
    }
});
