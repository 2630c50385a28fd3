//! What a worker's partial costs at 512 x 512, stage by stage, in one run:
//! `cargo bench -p sppm-worker --bench partial [-- SCENE]`.
//!
//! - the camera pass (with and without next-event estimation) and the
//!   grid, on the rayon pool;
//! - one iteration's photons (262,144) traced, then added to a fresh and
//!   to a reused partial, on every core and on one;
//! - the take, the wire encoding (varints), and zstd of the same message
//!   for comparison (what tonic's compression would cost), then the
//!   coordinator's decode, and a relay's add of a child's partial.

mod common;
use prost::Message;
use sppm_proto::iteration::RegionSums;
use sppm_worker::integrators::sppm::{
    IterationPoints, IterationSettings, Partial, camera_pass, trace_batch,
};
use sppm_worker::scene::Scene;
use std::time::Instant;

fn ms(t: Instant) -> String {
    format!("{:7.1} ms", t.elapsed().as_secs_f64() * 1e3)
}

fn main() {
    let path = common::scene_path();
    let scene = Scene::open(std::path::Path::new(&path)).expect("scene");
    let (w, h) = (512u32, 512u32);
    let regions = (w * h) as usize;
    let s = IterationSettings {
        width: w,
        height: h,
        ..Default::default()
    };
    let cores = rayon::current_num_threads();
    println!("scene {path}, {w} x {h}, {cores} threads");

    let t = Instant::now();
    let _ = camera_pass(&scene, &s, 0, 0, 0..h);
    println!("camera pass, every row's direct light {}", ms(t));
    let t = Instant::now();
    let (points, _) = camera_pass(&scene, &s, 0, 0, 0..0);
    println!("camera pass, no direct light          {}", ms(t));
    let diag = (scene.bounds.1 - scene.bounds.0).length();
    let radii = vec![4.0 * diag / w as f32; regions];
    let t = Instant::now();
    let pts = IterationPoints::new(std::sync::Arc::new(points), &radii);
    println!(
        "grid                                  {} ({:.1} MB, {:.0} bytes a visible point)",
        ms(t),
        pts.grid.bytes() as f64 / 1e6,
        pts.grid.bytes() as f64 / pts.points.len().max(1) as f64
    );

    let photons = 262_144;
    let unit = s.flux;
    let t = Instant::now();
    let d = trace_batch(&scene, &pts, &s, (0, 0, photons));
    let deposits: usize = d.chunks.iter().map(|c| c.len()).sum();
    println!(
        "trace {photons} photons              {} ({deposits} deposits kept as lists, {} dense sums)",
        ms(t),
        d.dense.len()
    );
    let mut partial = Partial::new(regions, unit);
    let t = Instant::now();
    partial.add_all(&d);
    println!("add, fresh partial                    {}", ms(t));
    let mut partial = partial.reuse(regions, unit);
    let t = Instant::now();
    partial.add_all(&d);
    println!("add, reused partial                   {}", ms(t));
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut single = Partial::new(regions, unit);
    one.install(|| {
        single.add_all(&d);
        single = std::mem::replace(&mut single, Partial::new(0, unit)).reuse(regions, unit);
        let t = Instant::now();
        single.add_all(&d);
        println!("add, reused partial, one thread       {}", ms(t));
    });

    let t = Instant::now();
    let sums = partial.take().expect("no overflow");
    println!(
        "take                                  {} ({} regions)",
        ms(t),
        sums.regions.len()
    );
    let t = Instant::now();
    let arrays = RegionSums {
        regions: sums.regions,
        phi: sums.phi,
        m: sums.m,
        bias: sums.bias,
    };
    let msg = arrays.encode(0, &[(0, photons)]);
    println!("encode (varints)                      {}", ms(t));
    let t = Instant::now();
    let bytes = msg.encode_to_vec();
    println!(
        "protobuf                              {} ({} bytes)",
        ms(t),
        bytes.len()
    );
    let t = Instant::now();
    let z = zstd::encode_all(&bytes[..], zstd::DEFAULT_COMPRESSION_LEVEL).unwrap();
    println!(
        "zstd of that, tonic's level           {} ({} bytes)",
        ms(t),
        z.len()
    );
    let t = Instant::now();
    let back = sppm_proto::pb::PhotonPartial::decode(&bytes[..]).unwrap();
    let decoded = RegionSums::decode(&back, regions).unwrap();
    println!("decode (protobuf, varints, checks)    {}", ms(t));
    assert_eq!(decoded, arrays);
    // What a relay does with each child's partial (the model's t_add).
    let t = Instant::now();
    let sum = arrays.add(&decoded).expect("no overflow");
    println!("relay add of a child's partial        {}", ms(t));
    assert_eq!(sum.regions.len(), arrays.regions.len());
    // A relay of 16 children, as `TakePartial` runs it: every partial
    // decoded at once on the pool, then added pairwise.
    let children: Vec<_> = (1..=16u64)
        .map(|k| {
            let mut p = back.clone();
            p.ranges[0].first = k * photons as u64;
            (format!("child {k}"), Ok(p))
        })
        .collect();
    let t = Instant::now();
    let relayed =
        sppm_worker::service::relay::add_up(back.clone(), children, regions, (0, regions as u32))
            .unwrap();
    println!(
        "relay of 16 children (decode, add)    {} ({} ranges)",
        ms(t),
        relayed.ranges.len()
    );
}
