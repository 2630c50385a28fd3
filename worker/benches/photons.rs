//! Photon tracing speed against the bare obvhs ray rate, measured in one
//! run on one core: `cargo bench -p sppm-worker --bench photons [-- SCENE]`.
//!
//! - bare rays: closest hits of rays leaving random points of random
//!   triangles in cosine-distributed directions (what photon bounces do);
//! - photon paths: SPPM's photon pass of iteration 0 (65,536 camera paths at
//!   256 x 256, the default initial radius), one thread;
//! - the ratio of the photon pass's rays per second to the bare rate.

use glam::Vec3;
use sppm_worker::geometry::offset_origin;
use sppm_worker::integrators::sppm::{
    FixedPoint, IterationPoints, Partial, SppmSettings, camera_pass, trace_batch,
};
use sppm_worker::sampling::{Frame, Purpose, Stream, cosine_hemisphere, uniform_triangle};
use sppm_worker::scene::Scene;
use std::time::Instant;

fn main() {
    let path = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with('-'))
        .unwrap_or_else(|| {
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../scenes/cornell-box/scene.gltf"
            )
            .into()
        });
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global()
        .unwrap();
    let scene = Scene::open(std::path::Path::new(&path)).expect("scene");

    // Bare closest-hit rate.
    let n_rays = 2_000_000u64;
    let mut rng = Stream::new(1, Purpose::Photon, 99, 0);
    let rays: Vec<(Vec3, Vec3)> = (0..n_rays)
        .map(|_| {
            let i = ((rng.next_f32() * scene.tris.len() as f32) as usize).min(scene.tris.len() - 1);
            let t = &scene.tris[i];
            let b = uniform_triangle(rng.next_2d());
            let p = t[0] * (1.0 - b.x - b.y) + t[1] * b.x + t[2] * b.y;
            let n = scene.normals[i];
            let d = Frame::new(n).to_world(cosine_hemisphere(rng.next_2d()));
            (
                offset_origin(p, n, d, sppm_worker::geometry::offset_scale(p, t)),
                d,
            )
        })
        .collect();
    let start = Instant::now();
    let mut hits = 0u64;
    for (o, d) in &rays {
        hits += scene.accel.intersect(*o, *d, f32::INFINITY).is_some() as u64;
    }
    let bare = n_rays as f64 / start.elapsed().as_secs_f64();

    // Photon pass.
    let s = SppmSettings {
        width: 256,
        height: 256,
        ..Default::default()
    };
    let (points, _) = camera_pass(&scene, &s, 0, 0, 0..0);
    let diag = (scene.bounds.1 - scene.bounds.0).length();
    let radii = vec![4.0 * diag / 256.0; 256 * 256];
    let pts = IterationPoints::new(std::sync::Arc::new(points), &radii);
    let photons = 262_144u32;
    let start = Instant::now();
    let mut partial = Partial::new(256 * 256, FixedPoint { exponent: -32 });
    partial.add_all(&trace_batch(&scene, &pts, &s, 0, 0, photons));
    let d = partial.take().expect("no overflow");
    let secs = start.elapsed().as_secs_f64();
    let per_core = photons as f64 / secs;
    let deposits: u64 = d.m.iter().map(|&m| m as u64).sum();
    println!("scene {path}: {} triangles", scene.tris.len());
    println!(
        "bare closest-hit rays: {:.2} M rays/s per core ({} of {} hit)",
        bare / 1e6,
        hits,
        n_rays
    );
    println!(
        "photon pass: {:.0} photon paths/s per core ({} photons in {:.2} s, {} deposits into {} regions)",
        per_core,
        photons,
        secs,
        deposits,
        d.regions.len()
    );
    println!("photon paths per bare ray-second: {:.3}", per_core / bare);

    // Thread scaling of the same batch: pools of 1 and of every core,
    // interleaved, the trace and the partial's add timed apart.
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let pools: Vec<_> = [1, cores]
        .iter()
        .map(|&n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
        })
        .collect();
    let mut best = [(f64::INFINITY, f64::INFINITY); 2];
    for _round in 0..3 {
        for (k, pool) in pools.iter().enumerate() {
            let start = Instant::now();
            let deposits = pool.install(|| trace_batch(&scene, &pts, &s, 1, 0, photons));
            let trace = start.elapsed().as_secs_f64();
            let start = Instant::now();
            partial.add_all(&deposits);
            let add = start.elapsed().as_secs_f64();
            best[k] = (best[k].0.min(trace), best[k].1.min(add));
        }
    }
    let _ = partial.take();
    for (k, n) in [1, cores].iter().enumerate() {
        println!(
            "{n} thread(s): trace {:.0} ms, add {:.1} ms (best of 3)",
            best[k].0 * 1e3,
            best[k].1 * 1e3
        );
    }
    println!(
        "trace speed-up with {cores} threads: {:.2}x",
        best[0].0 / best[1].0
    );
}
