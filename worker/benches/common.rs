//! What the worker's benches share: the scene they load.

/// The scene named by the first argument that is not a flag (cargo bench
/// passes `--bench`), or the shipped cornell-box.
pub fn scene_path() -> String {
    std::env::args()
        .skip(1)
        .find(|a| !a.starts_with('-'))
        .unwrap_or_else(|| {
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../scenes/cornell-box/scene.gltf"
            )
            .into()
        })
}
