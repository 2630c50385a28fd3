//! What the divided camera pass costs a worker at 512 x 512, in one run,
//! on one thread (as a one-thread worker of `sppm bench scaling`):
//! `cargo bench -p sppm-worker --bench points [-- SCENE]`.
//!
//! - the whole camera pass (every row's points, direct light for all) and
//!   half of it (the rows and direct light of one of two workers);
//! - the points of that half encoded (`service::points`) at zstd levels 1,
//!   -3 and -7, their bytes, and the decode of the other half's;
//! - the grid over all points, which every worker builds either way.

mod common;
use sppm_worker::integrators::sppm::{
    IterationPoints, IterationSettings, camera_pass, camera_pass_rows,
};
use sppm_worker::scene::Scene;
use sppm_worker::service::points;
use std::time::Instant;

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

fn main() {
    let path = common::scene_path();
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global()
        .expect("one thread");
    let scene = Scene::open(std::path::Path::new(&path)).expect("scene");
    let (w, h) = (512u32, 512u32);
    let s = IterationSettings {
        width: w,
        height: h,
        ..Default::default()
    };
    println!("scene {path}, {w} x {h}, 1 thread");
    let _ = camera_pass(&scene, &s, 0, 0, 0..h);
    let t = Instant::now();
    let (all, _) = camera_pass(&scene, &s, 1, 1, 0..h);
    println!(
        "whole camera pass            {:7.1} ms, {} points",
        ms(t),
        all.len()
    );
    let t = Instant::now();
    let (half, _) = camera_pass_rows(&scene, &s, (1, 1), 0..h / 2, 0..h / 2);
    println!("half of it (one of two)      {:7.1} ms", ms(t));
    let (other, _) = camera_pass_rows(&scene, &s, (1, 1), h / 2..h, h / 2..h);
    for level in [1, -3, -7] {
        let t = Instant::now();
        let bytes = points::encode_at(&half, level);
        let enc = ms(t);
        let theirs = points::encode_at(&other, level);
        let t = Instant::now();
        let got = points::decode(h / 2, h - h / 2, (w, 1), &theirs).expect("decodes");
        let dec = ms(t);
        assert_eq!(got.len(), other.len());
        println!(
            "zstd {level:>2}: encode {enc:6.1} ms, {:5.2} MB ({:4.1} B a point), decode of the other half {dec:6.1} ms",
            bytes.len() as f64 / 1e6,
            bytes.len() as f64 / half.len() as f64
        );
    }
    let radii = vec![0.01f32; (w * h) as usize];
    let t = Instant::now();
    let _grid = IterationPoints::new(std::sync::Arc::new(all), &radii);
    println!("grid over all points         {:7.1} ms", ms(t));
}
