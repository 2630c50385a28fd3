//! Support for the tests: writing small glTF scenes, finding and running the
//! real binaries, reading EXR images and comparing them.

pub mod checkpoint;
pub mod fault;
pub mod gltf;
pub mod image;
pub mod netns;
pub mod procs;
pub mod refusal;
pub mod texture;
