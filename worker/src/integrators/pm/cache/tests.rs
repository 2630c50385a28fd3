use super::*;
use crate::integrators::pm::gather::{strata, stratum_dir};

/// A point under an emitting ceiling at height `H` whose radiance varies
/// along x (a smooth step, different per channel): the hemisphere seen
/// from `p` with normal `n`, stratified like the gather.
const H: f32 = 1.0;

fn ceiling(x: f32) -> Vec3 {
    let s = (x / 0.7).tanh();
    Vec3::new(1.0 + 0.8 * s, 1.0 - 0.5 * s, 0.3)
}

fn hemisphere_at(p: Vec3, n: Vec3, rays: u32) -> (Hemisphere, Frame) {
    let (m, nn) = strata(rays);
    let frame = Frame::new(n);
    let mut h = Hemisphere {
        m,
        n: nn,
        l: vec![],
        dist: vec![],
        dirs: vec![],
    };
    for j in 0..m {
        for k in 0..nn {
            // Stratum centres: the same directions at every point, so that
            // finite differences see the change of the scene only.
            let dir = stratum_dir(j, k, m, nn, Vec2::splat(0.5));
            let w = frame.to_world(dir);
            let (l, t) = if w.z > 1e-6 {
                let t = (H - p.z) / w.z;
                (ceiling(p.x + t * w.x), t)
            } else {
                (Vec3::ZERO, f32::INFINITY)
            };
            h.l.push(l);
            h.dist.push(t);
            h.dirs.push(dir);
        }
    }
    (h, frame)
}

fn e_at(p: Vec3, n: Vec3, rays: u32) -> Vec3 {
    let (h, f) = hemisphere_at(p, n, rays);
    irradiance(&h, &f).0
}

#[test]
fn constant_ceiling_gives_pi_l_and_no_gradient() {
    let (m, n) = strata(64);
    assert_eq!((m, n), (5, 13));
    let frame = Frame::new(Vec3::Z);
    let h = Hemisphere {
        m,
        n,
        l: vec![Vec3::splat(2.0); (m * n) as usize],
        dist: vec![1.5; (m * n) as usize],
        dirs: vec![Vec3::Z; (m * n) as usize],
    };
    let (e, rot, trans, harmonic) = irradiance(&h, &frame);
    assert!(
        (e - Vec3::splat(2.0 * PI)).abs().max_element() < 1e-4,
        "{e}"
    );
    assert!(trans.iter().all(|g| g.length() < 1e-5), "{trans:?}");
    // A uniform sky still has a rotational gradient of zero by symmetry.
    assert!(rot.iter().all(|g| g.length() < 1e-3), "{rot:?}");
    assert!((harmonic - 1.5).abs() < 1e-5);
}

/// The translational gradient against central differences of the
/// irradiance itself, along x (where the ceiling changes) and y (where it
/// does not).
#[test]
fn translational_gradient_matches_finite_differences() {
    let rays = 40_000;
    for x0 in [-0.4f32, 0.0, 0.3] {
        let p = Vec3::new(x0, 0.0, 0.0);
        let (h, f) = hemisphere_at(p, Vec3::Z, rays);
        let (_, _, trans, _) = irradiance(&h, &f);
        let d = 0.01;
        let fd = (e_at(p + Vec3::X * d, Vec3::Z, rays) - e_at(p - Vec3::X * d, Vec3::Z, rays))
            / (2.0 * d);
        for c in 0..2 {
            let g = trans[c];
            assert!(
                (g.x - fd[c]).abs() < 0.05 * fd[c].abs() + 0.01,
                "x0 {x0} channel {c}: gradient {g} vs finite difference {}",
                fd[c]
            );
            assert!(g.y.abs() < 0.02, "x0 {x0}: {g}");
        }
        // Blue is constant: no gradient.
        assert!(trans[2].length() < 1e-3, "{:?}", trans[2]);
    }
}

/// The rotational gradient against central differences over a tilt of
/// the normal about y: n_i x n = angle * y, so dE/dangle = y . grad_r.
#[test]
fn rotational_gradient_matches_finite_differences() {
    let rays = 40_000;
    let p = Vec3::new(0.2, 0.0, 0.0);
    let (h, f) = hemisphere_at(p, Vec3::Z, rays);
    let (_, rot, _, _) = irradiance(&h, &f);
    let d = 0.01f32;
    let tilt = |a: f32| Vec3::new(a.sin(), 0.0, a.cos());
    let fd = (e_at(p, tilt(d), rays) - e_at(p, tilt(-d), rays)) / (2.0 * d);
    for c in 0..2 {
        assert!(
            (rot[c].y - fd[c]).abs() < 0.05 * fd[c].abs() + 0.01,
            "channel {c}: gradient {} vs finite difference {}",
            rot[c],
            fd[c]
        );
    }
}

#[test]
fn interpolation_uses_valid_records_and_their_gradients() {
    let rays = 4096;
    let radii = Radii {
        min: 0.01,
        max: 5.0,
    };
    let vp = |p: Vec3| VisiblePoint {
        p,
        n: Vec3::Z,
        wo: Vec3::Z,
        bsdf: Bsdf::Lambert(crate::bsdf::Lambert { albedo: Vec3::ONE }),
        ng: Vec3::Z,
        offset: 1e-4,
        beta: Vec3::ONE,
        pixel: 0,
        footprint: 0.0,
    };
    let p0 = Vec3::new(0.0, 0.0, 0.0);
    let (h, _) = hemisphere_at(p0, Vec3::Z, rays);
    let rec = Record::new(&vp(p0), &h, radii).unwrap();
    // The harmonic mean distance to a ceiling 1 m up is 1 / E[cos] = 1.5 m
    // over a cosine-distributed hemisphere; E / |grad| may only shorten it.
    assert!(rec.r > 0.01 && rec.r <= 1.5 + 1e-3, "{}", rec.r);
    let set = RecordSet::new(vec![rec], 0.3);
    // At the record: its own irradiance.
    let e0 = set.irradiance(p0, Vec3::Z).unwrap();
    assert!((e0 - rec.e).abs().max_element() < 1e-5);
    // Near it: the gradient's first-order step, closer to the truth than
    // the record's value alone.
    let q = Vec3::new(0.2 * rec.r, 0.0, 0.0);
    let near = set.irradiance(q, Vec3::Z).unwrap();
    let truth = e_at(q, Vec3::Z, rays);
    assert!(
        (near - truth).abs().max_element() < (rec.e - truth).abs().max_element(),
        "{near} vs truth {truth} (record {})",
        rec.e
    );
    // Too far, or facing away: no record is valid.
    assert!(
        set.irradiance(Vec3::new(rec.r, 0.0, 0.0), Vec3::Z)
            .is_none()
    );
    assert!(set.irradiance(p0, Vec3::X).is_none());
    // A record in front of the point (above it) is not used.
    assert!(
        set.irradiance(p0 - Vec3::Z * 0.1 * rec.r, Vec3::Z)
            .is_none()
    );
}

#[test]
fn candidates_cover_every_pixel_once_over_the_levels() {
    let tile = Tile {
        x0: 0,
        y0: 0,
        x1: 70,
        y1: 40,
    };
    let mut seen = vec![0u32; 70 * 40];
    for level in 0..LEVELS {
        for (x, y) in candidates(tile, level) {
            seen[(y * 70 + x) as usize] += 1;
        }
    }
    assert!(seen.iter().all(|&c| c == 1));
    assert_eq!(candidates(tile, 0).len(), 3 * 2);
}
