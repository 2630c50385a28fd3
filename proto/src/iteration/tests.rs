//! Unit tests of `iteration`.

use super::*;

fn every_field_set() -> IterationSettings {
    IterationSettings {
        width: 640,
        height: 480,
        seed: 7,
        max_depth: 9,
        max_photon_depth: 4,
        lens: Lens {
            aperture_radius: Some(0.01),
            focus_distance: Some(3.0),
        },
        shutter: Some((0.25, 0.5)),
        kernel: Kernel::Disk,
        photon_sampler: Sequence::Sobol,
        camera_sampler: Sequence::Sobol,
        specular_paths: 16,
        edge_paths: 64,
        footprint: Some(FootprintRadius {
            scale: 4.0,
            max: 0.05,
        }),
        flux: FluxUnit { exponent: -29 },
        eye_rays: 8,
        eye_points: 2,
        photon_chains: Some(PhotonChains {
            length: 1000,
            photons: 5500,
        }),
    }
}

/// Every field survives the wire and the checkpoint's bytes; a
/// field left out of either conversion fails here.
#[test]
fn settings_round_trip_through_their_message() {
    for s in [IterationSettings::default(), every_field_set()] {
        let m = pb::IterationSettings::from(&s);
        assert_eq!(IterationSettings::try_from(&m), Ok(s));
        assert_eq!(IterationSettings::from_bytes(&s.to_bytes()), Ok(s));
    }
    assert_ne!(
        IterationSettings::default().to_bytes(),
        every_field_set().to_bytes()
    );
}

/// Every field that differs is named, by its flag; none is named twice.
#[test]
fn differences_name_every_field() {
    let (a, b) = (IterationSettings::default(), every_field_set());
    let d = a.differences(&b);
    // Every field of the struct differs between the two.
    assert_eq!(d.len(), 18, "{d:#?}");
    assert!(d.iter().any(|l| l.starts_with("--max-photon-depth (0 ")));
    assert!(a.differences(&a).is_empty());
}

#[test]
fn bad_settings_are_refused_by_name() {
    let good = pb::IterationSettings::from(&IterationSettings::default());
    let refused = |f: &dyn Fn(&mut pb::IterationSettings)| {
        let mut m = good;
        f(&mut m);
        IterationSettings::try_from(&m).unwrap_err().to_string()
    };
    assert!(refused(&|m| m.width = 0).contains("image size 0x512"));
    assert!(refused(&|m| m.height = MAX_SIDE + 1).contains("image size"));
    assert!(refused(&|m| m.aperture_radius = Some(f32::NAN)).contains("lens"));
    assert!(refused(&|m| m.shutter_open = Some(1.0)).contains("shutter"));
    assert!(refused(&|m| m.kernel = 9).contains("kernel 9"));
    assert!(refused(&|m| m.photon_sampler = 9).contains("photon sampler 9"));
    assert!(refused(&|m| m.camera_sampler = 9).contains("camera sampler 9"));
    assert!(refused(&|m| m.specular_paths = 257).contains("specular paths 257"));
    assert!(refused(&|m| m.edge_paths = 300).contains("edge paths 300"));
    assert!(refused(&|m| m.flux_exponent = 301).contains("flux exponent 301"));
    assert!(refused(&|m| m.eye_rays = 257).contains("eye rays 257"));
    assert!(refused(&|m| m.eye_points = 2).contains("eye points 2"));
    let chains = |length, photons| {
        move |m: &mut pb::IterationSettings| {
            m.photon_chains = Some(pb::PhotonChains { length, photons })
        }
    };
    assert!(refused(&chains(0, 10)).contains("photon chains of length 0"));
    assert!(refused(&chains(MAX_CHAIN_LENGTH + 1, 10)).contains("photon chains of length"));
    assert!(refused(&chains(10, 0)).contains("for 0 photons"));
    let zero_scale = |m: &mut pb::IterationSettings| {
        m.footprint_radius = Some(pb::FootprintRadius {
            scale: 0.0,
            max: 1.0,
        })
    };
    assert!(refused(&zero_scale).contains("footprint radius scale"));
    // Unset specular paths (proto3's 0) are the path alone.
    let mut m = good;
    m.specular_paths = 0;
    m.edge_paths = 0;
    let unset = IterationSettings::try_from(&m).unwrap();
    assert_eq!((unset.specular_paths, unset.edge_paths), (1, 1));
    m.eye_rays = 0;
    m.eye_points = 0;
    let unset = IterationSettings::try_from(&m).unwrap();
    assert_eq!((unset.eye_rays, unset.eye_points), (1, 1));
}

#[test]
fn the_flux_unit_scales_exactly_both_ways() {
    for e in [-300, -32, 0, 7, 300] {
        let u = FluxUnit { exponent: e };
        assert_eq!(u.watts(), f64::powi(2.0, e));
        assert_eq!(u.per_watt(), f64::powi(2.0, -e));
        assert_eq!(u.watts() * u.per_watt(), 1.0);
    }
}

#[test]
fn a_footprint_radius_stays_within_its_bounds() {
    let f = FootprintRadius {
        scale: 4.0,
        max: 1.0,
    };
    assert_eq!(f.radius(0.1), 0.4);
    assert_eq!(f.radius(0.0), 1.0);
    assert_eq!(f.radius(1.0), 1.0);
    assert_eq!(f.radius(1e-9), 1.0 / 1024.0);
    assert_eq!(f.radius(f32::NAN), 1.0);
}

#[test]
fn the_flux_unit_is_a_power_of_two_below_the_light_power() {
    // 2^-32 of the power rounded up to a power of two.
    assert_eq!(FluxUnit::for_power(1.0).exponent, -32);
    assert_eq!(FluxUnit::for_power(100.0).exponent, 7 - 32);
    assert_eq!(FluxUnit::for_power(0.0).exponent, -32);
    assert_eq!(FluxUnit::for_power(f64::NAN).exponent, -32);
    assert_eq!(FluxUnit::for_power(1e300).exponent, 300);
    let u = FluxUnit { exponent: -32 };
    assert_eq!(u.value(1 << 32), 1.0);
    assert_eq!(u.value(-(3 << 30)), -0.75);
}

/// The value of a sum is `q as f64 * 2^e` to the bit, whether q fits an
/// i64 (the fast path) or not, and the scale is 2^e for every exponent.
#[test]
fn a_sum_s_value_is_the_i128_conversion_to_the_bit() {
    let mut x = 0x2545_F491_4F6C_DD1Du64;
    let mut qs: Vec<i128> = vec![0, 1, -1, i64::MAX as i128, i64::MIN as i128];
    qs.extend([
        i64::MAX as i128 + 1,
        i64::MIN as i128 - 1,
        i128::MAX,
        i128::MIN,
    ]);
    for _ in 0..10_000 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        // Every magnitude, odd low bits (so rounding happens), both signs.
        let q = (x as i128) << (x % 70) | 1;
        qs.extend([q, -q, (x >> (x % 64)) as i128]);
    }
    for e in [-1074, -1023, -1022, -300, -32, 0, 7, 300, 1023, 1024] {
        let u = FluxUnit { exponent: e };
        assert_eq!(u.watts().to_bits(), f64::powi(2.0, e).to_bits(), "2^{e}");
        for &q in &qs {
            let want = q as f64 * f64::powi(2.0, e);
            assert_eq!(u.value(q).to_bits(), want.to_bits(), "{q} at 2^{e}");
        }
    }
}

/// Chain c's photons: [c L, (c + 1) L), the last cut at the iteration's.
#[test]
fn chains_cover_the_iteration_once() {
    let c = PhotonChains {
        length: 1000,
        photons: 5500,
    };
    let got: Vec<(u64, u64)> = (0..7).map(|k| c.steps(k)).collect();
    let want = [
        (0, 1000),
        (1000, 2000),
        (2000, 3000),
        (3000, 4000),
        (4000, 5000),
        (5000, 5500),
        (5500, 5500),
    ];
    assert_eq!(got, want);
    assert_eq!(c.steps(u64::MAX), (5500, 5500));
}
