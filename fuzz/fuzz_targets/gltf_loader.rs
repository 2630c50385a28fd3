//! The worker's glTF/GLB loader on any bytes: a scene, or an error that
//! names what is wrong; never a panic, an abort or a hang. Seeds: the
//! project's scenes as GLB files (`fuzz/make_seeds.py`).
#![no_main]

use libfuzzer_sys::fuzz_target;
use sppm_proto::pb::SceneBundle;

fuzz_target!(|data: &[u8]| {
    let bundle = SceneBundle {
        main_name: "fuzz.glb".into(),
        main: data.to_vec().into(),
        files: Vec::new(),
    };
    let _ = sppm_worker::scene::Scene::from_bundle(&bundle);
});
