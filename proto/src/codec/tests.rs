use super::*;
use crate::iteration::RegionSums;

#[test]
fn f32_arrays_round_trip_and_bad_ones_are_named() {
    let v = [0.0f32, 1.5, 3.25e-8, 7.0];
    assert_eq!(unpack_non_negative(&pack_f32(&v), "radii", 4).unwrap(), v);
    assert!(matches!(
        unpack_non_negative(&pack_f32(&v), "radii", 5),
        Err(CodecError::Length {
            got: 16,
            want: 20,
            ..
        })
    ));
    let e = unpack_non_negative(&pack_f32(&[1.0, f32::NAN]), "direct light", 2).unwrap_err();
    assert!(
        e.to_string().starts_with("direct light: value NaN at 1"),
        "{e}"
    );
    let e = unpack_non_negative(&pack_f32(&[-1.0]), "radiance", 1).unwrap_err();
    assert!(matches!(e, CodecError::Negative { index: 0, .. }));
}

/// Compressed radii round-trip; garbage, a frame that inflates past what
/// was asked (a zstd bomb) and a short one are named, never allocated.
#[test]
fn compressed_f32_arrays_round_trip_and_never_inflate_past_the_length() {
    let v: Vec<f32> = (0..1000).map(|i| i as f32 * 0.5).collect();
    let b = pack_f32_zstd(&v);
    assert!(b.len() < v.len() * 4);
    assert_eq!(unpack_non_negative_zstd(&b, "radii", 1000).unwrap(), v);
    let e = unpack_non_negative_zstd(&b, "radii", 999).unwrap_err();
    assert!(
        matches!(e, CodecError::Compressed { want: 3996, .. }),
        "{e}"
    );
    let e = unpack_non_negative_zstd(&b, "radii", 1001).unwrap_err();
    assert!(
        matches!(
            e,
            CodecError::Length {
                got: 4000,
                want: 4004,
                ..
            }
        ),
        "{e}"
    );
    let e = unpack_non_negative_zstd(b"not zstd", "radii", 4).unwrap_err();
    assert!(e.to_string().starts_with("radii: not a zstd frame"), "{e}");
    let bomb = pack_f32_zstd(&vec![0.0; 1 << 22]);
    assert!(unpack_non_negative_zstd(&bomb, "radii", 16).is_err());
    let e = unpack_non_negative_zstd(&pack_f32_zstd(&[1.0, -2.0]), "radii", 2).unwrap_err();
    assert!(matches!(e, CodecError::Negative { index: 1, .. }));
}

fn partial() -> RegionSums {
    RegionSums {
        regions: vec![1, 5, 9],
        phi: vec![[1, 2, 3], [0, 0, 5], [4, 0, i64::MAX]],
        m: vec![2, 1, 7],
        bias: vec![[-1, 0, 2], [0; 3], [1000, i64::MIN, 0]],
    }
}

#[test]
fn partials_round_trip_with_their_ranges() {
    let d = partial();
    let msg = d.encode(3, &[(0, 50), (100, 50)]);
    assert_eq!(msg.iteration, 3);
    assert_eq!((msg.ranges[1].first, msg.ranges[1].count), (100, 50));
    assert_eq!(RegionSums::decode(&msg, 10).unwrap(), d);
    assert_eq!(
        RegionSums::decode(&RegionSums::default().encode(0, &[]), 1).unwrap(),
        RegionSums::default()
    );
}

#[test]
fn every_fault_in_a_partial_is_named() {
    let bad = |f: &dyn Fn(&mut pb::PhotonPartial), regions: usize| {
        let mut msg = partial().encode(0, &[(0, 1)]);
        f(&mut msg);
        RegionSums::decode(&msg, regions).unwrap_err().to_string()
    };
    let varints = |v: &[u64]| {
        let mut out = Vec::new();
        v.iter().for_each(|&x| put(&mut out, x));
        bytes::Bytes::from(out)
    };
    assert!(bad(&|_| {}, 9).contains("entry 2 names region 9, outside"));
    // A gap that would wrap past u64 is outside too, not a small region.
    let e = bad(&|m| m.regions = varints(&[1, u64::MAX, 0]), 10);
    assert!(
        e.contains("entry 1 names region 18446744073709551615"),
        "{e}"
    );
    let e = bad(
        &|m| m.regions = m.regions.slice(..2).into_iter().chain([0x80]).collect(),
        10,
    );
    assert!(e.contains("entry 2 region: torn varint"), "{e}");
    let e = bad(&|m| m.m = varints(&[2, 0, 7]), 10);
    assert!(e.contains("entry 1 region 5 has photon count 0"), "{e}");
    let e = bad(&|m| m.m = varints(&[2, 1 << 32, 7]), 10);
    assert!(e.contains("photon count 4294967296"), "{e}");
    let e = bad(&|m| m.phi = varints(&[1, 2, 3, 0, 0, 5, 4, 0, 1 << 63]), 10);
    assert!(
        e.contains("entry 2 flux 9223372036854775808 is out of range"),
        "{e}"
    );
    let e = bad(&|m| m.phi = varints(&[1, 2, 3]), 10);
    assert!(
        e.contains("flux: 3 values, expected 9 for 3 regions"),
        "{e}"
    );
    let e = bad(&|m| m.bias = varints(&[0; 10]), 10);
    assert!(e.contains("bias: 9 values and bytes left over"), "{e}");
}

#[test]
fn zigzag_maps_every_sign_and_extreme_back() {
    for v in [
        0,
        1,
        -1,
        2,
        -2,
        i64::MAX,
        i64::MIN,
        12345678901234,
        -98765432109876,
    ] {
        assert_eq!(unzigzag(zigzag(v)), v);
    }
    // Small magnitudes of either sign stay one byte.
    assert!(zigzag(-64) < 128 && zigzag(63) < 128);
}

#[test]
fn photons_round_trip_within_the_direction_quantum() {
    let mut photons = Vec::new();
    for i in 0..500 {
        let (a, b) = (i as f32 * 0.37, i as f32 * 0.11);
        let d = [a.sin() * b.cos(), a.sin() * b.sin(), a.cos()];
        photons.push(WirePhoton {
            position: [i as f32, -2.0 * i as f32, 1e-3],
            power: [0.5, i as f32, 0.0],
            direction: d,
        });
    }
    let mut bytes = Vec::new();
    pack_photons(&photons, &mut bytes);
    assert_eq!(bytes.len(), 500 * PHOTON_BYTES);
    assert_eq!(entries(&bytes, PHOTON_BYTES, "x").unwrap(), 500);
    let back = unpack_photons(&bytes, "x").unwrap();
    for (p, q) in photons.iter().zip(&back) {
        assert_eq!((p.position, p.power), (q.position, q.power));
        let dot: f32 = (0..3).map(|c| p.direction[c] * q.direction[c]).sum();
        // 16 bits a side: well under a thousandth of a radian.
        assert!(
            dot > 1.0 - 1e-6,
            "{:?} came back as {:?}",
            p.direction,
            q.direction
        );
    }
    assert!(matches!(
        unpack_photons(&bytes[..27], "caustic"),
        Err(CodecError::Torn {
            what: "caustic",
            got: 27,
            ..
        })
    ));
    bytes[PHOTON_BYTES + 12..PHOTON_BYTES + 16].copy_from_slice(&(-1f32).to_le_bytes());
    assert!(matches!(
        unpack_photons(&bytes, "global"),
        Err(CodecError::Entry { index: 1, .. })
    ));
}

#[test]
fn records_round_trip_and_bad_ones_are_named() {
    let r = WireRecord {
        position: [1.0, 2.0, 3.0],
        normal: [0.0, 1.0, 0.0],
        irradiance: [0.5, 0.25, 0.0],
        radius: 0.1,
        rotational: [[1.0, -1.0, 0.5], [0.0; 3], [2.0, 3.0, 4.0]],
        translational: [[-7.0, 0.0, 0.0], [0.0, 8.0, 0.0], [0.0, 0.0, 9.0]],
    };
    let mut bytes = Vec::new();
    pack_records(&[r, r], &mut bytes);
    assert_eq!(bytes.len(), 2 * RECORD_BYTES);
    assert_eq!(unpack_records(&bytes, "records").unwrap(), vec![r, r]);
    assert_eq!(entries(&bytes, RECORD_BYTES, "records").unwrap(), 2);
    assert!(matches!(
        entries(&bytes[..5], RECORD_BYTES, "records"),
        Err(CodecError::Torn { got: 5, .. })
    ));
    for broken in [
        WireRecord { radius: 0.0, ..r },
        WireRecord {
            normal: [0.0, 2.0, 0.0],
            ..r
        },
        WireRecord {
            irradiance: [-1.0, 0.0, 0.0],
            ..r
        },
        WireRecord {
            position: [f32::NAN, 0.0, 0.0],
            ..r
        },
    ] {
        let mut b = Vec::new();
        pack_records(&[r, broken], &mut b);
        assert!(matches!(
            unpack_records(&b, "records"),
            Err(CodecError::Entry { index: 1, .. })
        ));
    }
}

#[test]
fn stripes_cover_every_region_once_and_a_stripe_keeps_to_its_own() {
    for regions in [0usize, 1, 7, 256, 262_144, 1_000_003] {
        for stripes in [0u32, 1, 2, 3, 16, 17] {
            let mut at = 0;
            for s in 0..stripes.max(1) {
                let (lo, hi) = stripe_bounds(regions, s, stripes).unwrap();
                assert_eq!(lo, at, "{regions} {stripes} {s}");
                assert!(hi >= lo);
                at = hi;
            }
            assert_eq!(at as usize, regions);
            assert_eq!(stripe_bounds(regions, stripes.max(1), stripes), None);
        }
    }
    let p = partial();
    let upper = p.stripe((3, 100));
    assert!(upper.regions.iter().all(|&r| r >= 3));
    let lower = p.stripe((0, 3));
    assert_eq!(lower.regions.len() + upper.regions.len(), p.regions.len());
    let msg = upper.encode(0, &[(0, 1)]);
    // Encoded in place, a stripe is the same message as its copy's.
    assert_eq!(p.encode_stripe((3, 100), 0, &[(0, 1)]), msg);
    assert_eq!(p.encode_stripe((0, 3), 0, &[]), lower.encode(0, &[]));
    assert_eq!(
        RegionSums::decode_stripe(&msg, 100, (3, 100)).unwrap(),
        upper
    );
    let e = RegionSums::decode_stripe(&p.encode(0, &[(0, 1)]), 100, (3, 100)).unwrap_err();
    assert!(e.to_string().contains("outside its stripe [3, 100)"), "{e}");
}

/// The inlined varint decoding reads what prost's reads, and refuses what
/// it refuses: torn, longer than ten bytes, past 64 bits.
#[test]
fn varints_decode_as_prost_decodes_them() {
    let mut cases: Vec<Vec<u8>> = vec![
        vec![],
        vec![0x80],
        vec![0x80, 0x00],
        vec![0xff; 9],
        [vec![0xff; 9], vec![0x01]].concat(),
        [vec![0xff; 9], vec![0x02]].concat(),
        vec![0xff; 11],
        [vec![0x80; 10], vec![0x00]].concat(),
    ];
    let mut x = 0x9E37_79B9_7F4A_7C15u64;
    for k in 0..2000 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let mut b = Vec::new();
        prost::encoding::encode_varint(x >> (k % 64), &mut b);
        b.push((x >> 8) as u8);
        cases.push(b.clone());
        b.truncate(b.len() / 2);
        cases.push(b);
    }
    for case in &cases {
        let (mut ours, mut theirs) = (&case[..], &case[..]);
        let want = prost::encoding::decode_varint(&mut theirs).ok();
        assert_eq!(take(&mut ours), want, "{case:02x?}");
        if want.is_some() {
            assert_eq!(ours.len(), theirs.len(), "{case:02x?}");
        }
    }
}
