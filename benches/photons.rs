//! Photon tracing speed against the bare obvhs ray rate, measured in one
//! run on one core: `cargo bench -p sppm-benches --bench photons [-- SCENE]`.
//!
//! - bare rays: closest hits of rays leaving random points of random
//!   triangles in cosine-distributed directions (what photon bounces do);
//! - rays a path: the photon walks alone, counted (a path's rays depend on
//!   its random stream only, not on the deposits);
//! - photon paths: SPPM's photon pass of iteration 0 (65,536 camera paths at
//!   256 x 256, the default initial radius), one thread;
//! - a whole render's photon passes: 32 iterations of 65,536 photons, new
//!   visible points each, the radii shrinking by the coordinator's own
//!   reduction (alpha 0.7, its default); only the photon passes are timed
//!   (trace, add, take);
//! - the ratio of each photon pass's rays per second to the bare rate, the
//!   whole render's as the line `photon-pass rays/s over bare rays/s: X`,
//!   against the bare rays cast again in 32 slices, one before each pass;
//! - the deposits a batch holds, against the regions.

use glam::Vec3;
use sppm_coordinator::sppm::{Region, merge};
use sppm_worker::geometry::offset_origin;
use sppm_worker::integrators::photon::walk;
use sppm_worker::integrators::sppm::{
    IterationPoints, IterationSettings, Partial, batch_bytes_bound, camera_pass, trace_batch,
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
    let bare_rays: Vec<(Vec3, Vec3)> = (0..n_rays)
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
    let cast = |rays: &[(Vec3, Vec3)]| {
        let start = Instant::now();
        let mut hits = 0u64;
        for (o, d) in rays {
            hits += scene.accel.intersect(*o, *d, f32::INFINITY).is_some() as u64;
        }
        (hits, start.elapsed().as_secs_f64())
    };
    let (hits, bare_secs) = cast(&bare_rays);
    let bare = n_rays as f64 / bare_secs;

    // Photon pass.
    let s = IterationSettings {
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
    let unit = s.flux;
    let mut partial = Partial::new(256 * 256, unit);
    let batch = trace_batch(&scene, &pts, &s, (0, 0, photons));
    let held = batch.bytes();
    partial.add_all(&batch);
    drop(batch);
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

    // Rays a path: the same photons' walks, no deposits.
    let start = Instant::now();
    let rays: u64 = (0..photons as u64)
        .map(|k| {
            let mut rng = Stream::new(s.seed, Purpose::Photon, 0, k);
            walk(&scene, &mut rng, s.max_depth, |_| true) as u64
        })
        .sum();
    let walk_secs = start.elapsed().as_secs_f64();
    let rays_per_path = rays as f64 / photons as f64;
    println!(
        "photon walks alone: {:.2} rays a path, {:.2} M rays/s ({:.3} of bare)",
        rays_per_path,
        rays as f64 / walk_secs / 1e6,
        rays as f64 / walk_secs / bare
    );
    println!(
        "iteration 0's photon pass: rays/s over bare rays/s: {:.3}",
        per_core * rays_per_path / bare
    );
    let bound = |threads| batch_bytes_bound(256 * 256, threads) as f64 / 1e6;
    println!(
        "a batch of {photons} photons held {:.1} MB ({:.0} bytes a region of 65,536); \
         a batch holds at most {:.1} MB on one thread, {:.1} MB on two",
        held as f64 / 1e6,
        held as f64 / 65536.0,
        bound(1),
        bound(2)
    );

    // A whole render's photon passes.
    let (iterations, per_iteration) = (32u64, 65_536u32);
    let r0 = 4.0 * diag as f64 / 256.0;
    let mut regions = vec![
        Region {
            n: 0.0,
            r2: r0 * r0,
            tau: [0.0; 3]
        };
        256 * 256
    ];
    let mut traced = 0.0;
    let mut first_last = (0.0, 0.0);
    // The bare rays again, a slice before each photon pass, so that the
    // ratio's two rates see the same phases of a shared host (measured:
    // the bare rate alone varied 1.6-2.6 M/s from run to run).
    let slices: Vec<&[(Vec3, Vec3)]> = bare_rays
        .chunks(bare_rays.len() / iterations as usize)
        .collect();
    let mut bare_between = 0.0;
    for i in 0..iterations {
        bare_between += cast(slices[i as usize]).1;
        let (points, _) = camera_pass(&scene, &s, i, i, 0..0);
        let radii: Vec<f32> = regions.iter().map(|r| r.r2.sqrt() as f32).collect();
        let pts = IterationPoints::new(std::sync::Arc::new(points), &radii);
        let start = Instant::now();
        partial.add_all(&trace_batch(&scene, &pts, &s, (i, 0, per_iteration)));
        let d = partial.take().expect("no overflow");
        let secs = start.elapsed().as_secs_f64();
        traced += secs;
        if i == 0 {
            first_last.0 = secs;
        }
        first_last.1 = secs;
        // Only the radii matter here: the flux is left out of tau.
        for (k, &j) in d.regions.iter().enumerate() {
            let r = &mut regions[j as usize];
            *r = merge(*r, [0.0; 3], d.m[k] as f64, 0.7, 1);
        }
    }
    let whole = (iterations * per_iteration as u64) as f64 / traced;
    let between: usize = slices[..iterations as usize].iter().map(|s| s.len()).sum();
    let bare_between = between as f64 / bare_between;
    let mean_r = regions.iter().map(|r| r.r2.sqrt()).sum::<f64>() / regions.len() as f64;
    println!(
        "a render's photon passes: {:.0} photon paths/s per core over {iterations} iterations of {per_iteration} \
         (first {:.0} ms, last {:.0} ms; mean radius {:.4} -> {:.4})",
        whole,
        first_last.0 * 1e3,
        first_last.1 * 1e3,
        r0,
        mean_r
    );
    println!(
        "bare closest-hit rays between the passes: {:.2} M rays/s",
        bare_between / 1e6
    );
    println!(
        "photon-pass rays/s over bare rays/s: {:.3}",
        whole * rays_per_path / bare_between
    );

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
            let deposits = pool.install(|| trace_batch(&scene, &pts, &s, (1, 0, photons)));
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
