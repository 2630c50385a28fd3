//! Unit tests of `partial`.

use super::*;

#[test]
fn any_grouping_and_order_of_deposits_gives_the_same_sums() {
    let unit = FluxUnit { exponent: -32 };
    let mut rng = crate::sampling::Stream::new(7, crate::sampling::Purpose::Photon, 0, 0);
    let deposits: Vec<Deposit> = (0..5000)
        .map(|_| {
            let j = (rng.next_f32() * 37.0) as u32;
            let v = |r: &mut crate::sampling::Stream| {
                Vec3::new(r.next_f32(), r.next_f32(), r.next_f32())
                    * 10f32.powi(-6 + (r.next_f32() * 8.0) as i32)
            };
            (j, v(&mut rng), v(&mut rng) - Vec3::splat(0.5))
        })
        .collect();
    let mut one = Partial::new(37, unit);
    one.add_all(&vec![Chunk::new(deposits.clone(), 37)].into());
    let whole = one.take().unwrap();
    // In reverse, in uneven chunks, over three partials summed after.
    let mut rev = deposits.clone();
    rev.reverse();
    let chunks: Vec<Chunk> = rev
        .chunks(333)
        .map(|c| Chunk::new(c.to_vec(), 37))
        .collect();
    let mut parts: Vec<Partial> = (0..3).map(|_| Partial::new(37, unit)).collect();
    for (i, c) in chunks.into_iter().enumerate() {
        parts[i % 3].add_all(&vec![c].into());
    }
    let mut phi = [[0i64; 3]; 37];
    let mut m = [0u32; 37];
    for p in &mut parts {
        let s = p.take().unwrap();
        for (k, &j) in s.regions.iter().enumerate() {
            m[j as usize] += s.m[k];
            let (sum, add) = (&mut phi[j as usize], s.phi[k]);
            *sum = [sum[0] + add[0], sum[1] + add[1], sum[2] + add[2]];
        }
    }
    for (k, &j) in whole.regions.iter().enumerate() {
        assert_eq!((m[j as usize], phi[j as usize]), (whole.m[k], whole.phi[k]));
    }
    // Taking empties it.
    assert_eq!(one.take().unwrap(), RegionSums::default());
}

/// Many deposits over several stripes, added stripe by stripe on
/// several threads, give what adding them one by one gives; the take
/// lists the regions in order across stripes; a reused partial starts
/// empty.
#[test]
fn striped_adds_on_threads_match_adds_one_by_one() {
    let unit = FluxUnit { exponent: -20 };
    let regions = 3 * STRIPE + 5;
    let mut rng = crate::sampling::Stream::new(9, crate::sampling::Purpose::Photon, 0, 0);
    let deposits: Vec<Deposit> = (0..200_000)
        .map(|_| {
            let j = ((rng.next_f32() * regions as f32) as usize).min(regions - 1) as u32;
            let v = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            (j, v, v - Vec3::splat(0.5))
        })
        .collect();
    let mut one = Partial::new(regions, unit);
    for &d in &deposits {
        assert!(one.add(d));
    }
    let chunks: Deposits = deposits
        .chunks(7000)
        .map(|c| Chunk::new(c.to_vec(), regions))
        .collect::<Vec<_>>()
        .into();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    let mut striped = Partial::new(regions, unit);
    striped.add((5, Vec3::ONE, Vec3::ONE));
    let mut striped = striped.reuse(regions, unit);
    pool.install(|| striped.add_all(&chunks));
    let (a, b) = (
        one.take().unwrap(),
        pool.install(|| striped.take().unwrap()),
    );
    assert!(a.regions.windows(2).all(|w| w[0] < w[1]));
    assert!(*a.regions.last().unwrap() as usize >= 3 * STRIPE);
    assert_eq!(a, b);
}

/// A batch of lists and dense sums adds what its deposits add one by
/// one; dense sums that overflowed, or of another unit, poison it.
#[test]
fn dense_sums_of_a_batch_add_as_their_deposits() {
    let unit = FluxUnit { exponent: -20 };
    let regions = 2 * STRIPE + 3;
    let mut rng = crate::sampling::Stream::new(3, crate::sampling::Purpose::Photon, 0, 0);
    let deposits: Vec<Deposit> = (0..60_000)
        .map(|_| {
            let j = ((rng.next_f32() * regions as f32) as usize).min(regions - 1) as u32;
            let v = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            (j, v, v - Vec3::splat(0.25))
        })
        .collect();
    let mut one = Partial::new(regions, unit);
    deposits.iter().for_each(|&d| assert!(one.add(d)));
    let mut dense = [Partial::new(regions, unit), Partial::new(regions, unit)];
    dense[0].add_each(&deposits[20_000..45_000]);
    dense[1].add_each(&deposits[45_000..]);
    let batch = Deposits {
        chunks: vec![Chunk::new(deposits[..20_000].to_vec(), regions)],
        dense: dense.into(),
        ..Default::default()
    };
    assert!(batch.bytes() >= 2 * regions * DENSE_BYTES + 20_000 * 28);
    let mut mixed = Partial::new(regions, unit);
    mixed.add_all(&batch);
    assert_eq!(mixed.take().unwrap(), one.take().unwrap());

    let mut bad = Partial::new(regions, FluxUnit { exponent: -10 });
    bad.add_each(&deposits[..10]);
    let mut p = Partial::new(regions, unit);
    p.add_all(&Deposits {
        chunks: Vec::new(),
        dense: vec![bad],
        ..Default::default()
    });
    assert!(p.take().is_err());
}

#[test]
fn overflow_is_detected_and_the_partial_refused() {
    let mut p = Partial::new(2, FluxUnit { exponent: -32 });
    // 2^29 W in one deposit is 2^61 units: two fit, four do not.
    let big = Vec3::splat(2f32.powi(29));
    assert!(p.add((1, big, Vec3::ZERO)));
    assert!(p.add((1, big, Vec3::ZERO)));
    assert!(p.add((1, big, Vec3::ZERO)));
    assert!(!p.add((1, big, Vec3::ZERO)));
    assert_eq!(p.take(), Err(Overflow { exponent: -32 }));
    // A non-finite deposit is refused too; the partial then starts afresh.
    assert!(!p.add((0, Vec3::splat(f32::NAN), Vec3::ZERO)));
    assert!(p.take().is_err());
    assert!(p.add((0, Vec3::ONE, Vec3::ZERO)));
    assert_eq!(p.take().unwrap().phi, vec![[1 << 32; 3]]);
}
