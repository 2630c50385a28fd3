//! The coordinator's fixed part of an iteration at 512 x 512, stage by
//! stage, in one run: `cargo bench -p sppm-coordinator --bench merge`.
//!
//! A synthetic partial (labelled as such: every region touched with
//! probability 0.94, as a real 262,144-photon iteration touches them, flux
//! and bias of the magnitudes a cornell-box partial holds) cut into the
//! default 16 stripes, then:
//!
//! - the stripes' decode and checks, at once on the pool (the take);
//! - the sum of the partials and the radius reduction with the error
//!   statistics (the merge), apart and in one pass (`merge_partials`,
//!   checked to give the same statistics);
//! - the radii for the next camera pass, packed and compressed;
//! - the image.
//!
//! Each stage is timed over 15 iterations of the same statistics; the
//! figures are the median and the least (the host's noise only ever adds).

use rayon::prelude::*;
use sppm_coordinator::sppm::partial::{signed, sum_partials_into};
use sppm_coordinator::sppm::{CheckedPartial, IterationSums, Regions};
use sppm_proto::codec;
use sppm_proto::iteration::{FluxUnit, RegionSums};
use std::time::Instant;

/// A small deterministic generator (SplitMix64), so the bench needs no
/// crate and gives the same partial every run.
struct Mix(u64);
impl Mix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

fn synthetic(regions: usize) -> RegionSums {
    let mut g = Mix(7);
    let mut p = RegionSums::default();
    for j in 0..regions as u32 {
        if g.next() % 100 >= 94 {
            continue;
        }
        let m = 1 + (g.next() % 6) as u32;
        p.regions.push(j);
        p.m.push(m);
        p.phi.push([0; 3].map(|_| (g.next() >> 28) as i64));
        p.bias
            .push([0; 3].map(|_| (g.next() >> 29) as i64 - (1 << 34)));
    }
    p
}

/// (median, least).
fn median(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[0])
}

fn main() {
    let (w, h) = (512u32, 512u32);
    let pixels = (w * h) as usize;
    let stripes = 16u32;
    let photons = 262_144u64;
    let unit = FluxUnit::for_power(10.0);
    let whole = synthetic(pixels);
    let bounds: Vec<(u32, u32)> = (0..stripes)
        .map(|k| codec::stripe_bounds(pixels, k, stripes).unwrap())
        .collect();
    let msgs: Vec<_> = bounds
        .iter()
        .map(|&b| whole.encode_stripe(b, 3, &[(0, photons as u32)]))
        .collect();
    let bytes: usize = msgs
        .iter()
        .map(|m| m.regions.len() + m.phi.len() + m.m.len() + m.bias.len())
        .sum();
    println!(
        "{w} x {h}, {} regions touched, {stripes} stripes, {:.1} MB, {} threads (synthetic partial)",
        whole.regions.len(),
        bytes as f64 / 1e6,
        rayon::current_num_threads()
    );

    let mut regions = Regions::new(w, h, 0.01, 0.7);
    let mut fused = regions.clone();
    let mut sums = IterationSums::default();
    let rounds = 15;
    let (mut decode, mut sum, mut merge, mut one_pass, mut radii, mut image) =
        (vec![], vec![], vec![], vec![], vec![], vec![]);
    for _ in 0..rounds {
        let t = Instant::now();
        let partials: Vec<CheckedPartial> = msgs
            .par_iter()
            .zip(&bounds)
            .map(|(m, &b)| {
                CheckedPartial::check_in(m, 3, photons, pixels, b).expect("a good partial")
            })
            .collect();
        decode.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        sum_partials_into(&mut sums, pixels, partials.iter().map(|p| &p.arrays), []);
        sum.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        regions.merge_iteration(&sums, unit, photons);
        merge.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        fused.merge_partials(
            &signed(partials.iter().map(|p| &p.arrays), []),
            unit,
            photons,
        );
        one_pass.push(t.elapsed().as_secs_f64());
        assert!(fused == regions, "the one pass gives the same statistics");
        let t = Instant::now();
        let packed = codec::pack_f32_zstd(&regions.radii_f32());
        radii.push(t.elapsed().as_secs_f64());
        assert!(!packed.is_empty());
        let t = Instant::now();
        let img = regions.image();
        image.push(t.elapsed().as_secs_f64());
        assert_eq!(img.rgb.len(), pixels * 3);
    }
    println!("{:<44} {:>10} {:>10}", "stage", "median", "least");
    let row = |name: &str, v: Vec<f64>| {
        let (mid, least) = median(v);
        println!("{name:<44} {:7.1} ms {:7.1} ms", mid * 1e3, least * 1e3);
    };
    row("decode and check the stripes (the take)", decode);
    row("sum the partials", sum);
    row("radius reduction and error statistics", merge);
    row("both in one pass (merge_partials)", one_pass);
    row("radii: f32, packed, zstd", radii);
    row("image", image);
}
