//! The irradiance cache (Ward, Rubinstein & Clear 1988) with irradiance
//! gradients (Ward & Heckbert 1992), for final gathering at Lambertian
//! visible points.
//!
//! A record holds the irradiance E_i at p_i with normal n_i, its validity
//! radius R_i (the harmonic mean distance of its gather rays, clamped to
//! [r_min, r_max] and to E / |grad_t E|, Krivanek et al. 2005), and the
//! rotational and translational gradients (the translational one shortened
//! where the radius clamp would let it change E by more than E). At a point (p, n) a record
//! weighs w_i = 1 / (|p - p_i| / R_i + sqrt(1 - n . n_i)) and is used when
//! w_i > 1 / a (a: the quality parameter); the estimate is
//! sum_i w_i (E_i + (n_i x n) . grad_r E_i + (p - p_i) . grad_t E_i) / sum_i w_i.
//!
//! Records are made in levels, so that they are the same on any number of
//! workers: level l's candidates are the pixel centres on a grid of
//! stride 32 / 2^l not on a coarser one; a candidate not yet covered by
//! the records of the levels before gets a record. Within a level the
//! candidates are independent of each other, so each level's tiles can go
//! to any worker and the records merged in tile order.

use super::gather::{Hemisphere, hemisphere};
use super::{Maps, PmSettings};
use crate::bsdf::Bsdf;
use crate::integrators::Tile;
use crate::integrators::visible::{VisiblePoint, follow_to_diffuse};
use crate::sampling::{Frame, Purpose, Stream};
use crate::scene::Scene;
use glam::{Vec2, Vec3};
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;
use std::f32::consts::PI;

/// Stride of level 0's candidate grid, in pixels.
pub const STRIDE0: u32 = 32;
/// Levels 0..LEVELS: strides 32, 16, 8, 4, 2, 1 (a protocol constant:
/// the coordinator asks for each level in turn).
pub const LEVELS: u32 = sppm_proto::codec::CACHE_LEVELS;

/// One irradiance record.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Record {
    pub p: Vec3,
    pub n: Vec3,
    /// Irradiance (RGB).
    pub e: Vec3,
    /// Validity radius.
    pub r: f32,
    /// Rotational gradient of each channel (world vectors).
    pub rot: [Vec3; 3],
    /// Translational gradient of each channel (world vectors).
    pub trans: [Vec3; 3],
}

/// The limits on a record's radius, from the size of a pixel in the scene.
#[derive(Clone, Copy, Debug)]
pub struct Radii {
    pub min: f32,
    pub max: f32,
}

impl Radii {
    /// 3 to 30 pixel footprints, a footprint taken as the scene's diagonal
    /// over the image's larger side (Tabellion & Lamorlette 2004 clamp in
    /// screen space likewise).
    pub fn for_image(scene: &Scene, width: u32, height: u32) -> Radii {
        let footprint = (scene.bounds.1 - scene.bounds.0).length() / width.max(height) as f32;
        Radii {
            min: 3.0 * footprint,
            max: 30.0 * footprint,
        }
    }
}

/// Irradiance, gradients and harmonic mean distance from a stratified
/// hemisphere (`h.dirs` in `frame`'s local coordinates).
///
/// The translational gradient sums, over the borders between strata, the
/// radiance difference across the border times the rate at which a move
/// of the point sweeps projected solid angle over it (Ward & Heckbert eq.
/// 8 and 9, as in Krivanek & Gautron's book, sec. 2.3):
/// - between (j-1, k) and (j, k), at theta_j- (sin^2 = j / M), moving
///   along u_k (the stratum's mid azimuth):
///   (2 pi / N) sin(theta_j-) cos^2(theta_j-) / min(r_j,k, r_j-1,k);
/// - between (j, k-1) and (j, k), at phi_k = 2 pi k / N, moving along
///   v_k- (perpendicular to that border):
///   (sin(theta_j+) - sin(theta_j-)) / min(r_j,k, r_j,k-1).
///
/// The second is the exact integral of cos(theta) over the border for a
/// constant distance; Ward & Heckbert's (cos theta_j- - cos theta_j+) /
/// sin(theta_j) lacks a cos(theta) factor. The unit tests check both
/// gradients against finite differences.
pub fn irradiance(h: &Hemisphere, frame: &Frame) -> (Vec3, [Vec3; 3], [Vec3; 3], f32) {
    let (m, n) = (h.m as usize, h.n as usize);
    let mut e = Vec3::ZERO;
    let mut rot = [Vec3::ZERO; 3];
    let mut trans = [Vec3::ZERO; 3];
    let mut inv_dist = 0.0f64;
    let idx = |j: usize, k: usize| j * n + k;
    let add = |g: &mut [Vec3; 3], dl: Vec3, dir: Vec3| {
        for c in 0..3 {
            g[c] += dir * dl[c];
        }
    };
    for j in 0..m {
        let sin2_minus = j as f32 / m as f32;
        let sin2_plus = (j + 1) as f32 / m as f32;
        let sin2_mid = (j as f32 + 0.5) / m as f32;
        let (sin_m, cos_m) = (sin2_minus.sqrt(), (1.0 - sin2_minus).sqrt());
        let sin_p = sin2_plus.sqrt();
        let tan_mid = (sin2_mid / (1.0 - sin2_mid)).sqrt();
        for k in 0..n {
            let l = h.l[idx(j, k)];
            let r = h.dist[idx(j, k)];
            e += l;
            if r.is_finite() && r > 0.0 {
                inv_dist += 1.0 / r as f64;
            }
            let phi_mid = 2.0 * PI * (k as f32 + 0.5) / n as f32;
            let phi_border = 2.0 * PI * k as f32 / n as f32;
            let u_k = Vec3::new(phi_mid.cos(), phi_mid.sin(), 0.0);
            // v_k: perpendicular to u_k in the tangent plane, at phi - pi/2.
            let v_k = Vec3::new(phi_mid.sin(), -phi_mid.cos(), 0.0);
            let v_border = Vec3::new(-phi_border.sin(), phi_border.cos(), 0.0);

            // Rotational: (pi / MN) sum_k v_k sum_j -tan(theta_j) L_jk.
            add(&mut rot, l * -tan_mid, v_k);

            // Translational, the theta border below stratum j.
            if j > 0 {
                let r_min = r.min(h.dist[idx(j - 1, k)]);
                if r_min.is_finite() && r_min > 0.0 {
                    let w = 2.0 * PI / n as f32 * sin_m * cos_m * cos_m / r_min;
                    add(&mut trans, (l - h.l[idx(j - 1, k)]) * w, u_k);
                }
            }
            // Translational, the phi border before stratum k.
            if n > 1 {
                let kp = (k + n - 1) % n;
                let r_min = r.min(h.dist[idx(j, kp)]);
                if r_min.is_finite() && r_min > 0.0 {
                    let w = (sin_p - sin_m) / r_min;
                    add(&mut trans, (l - h.l[idx(j, kp)]) * w, v_border);
                }
            }
        }
    }
    let scale = PI / (m * n) as f32;
    let e = e * scale;
    for c in 0..3 {
        rot[c] = frame.to_world(rot[c] * scale);
        trans[c] = frame.to_world(trans[c]);
    }
    let harmonic = if inv_dist > 0.0 {
        ((m * n) as f64 / inv_dist) as f32
    } else {
        f32::INFINITY
    };
    (e, rot, trans, harmonic)
}

impl Record {
    /// A record at `vp` from its gathered hemisphere.
    pub fn new(vp: &VisiblePoint, h: &Hemisphere, radii: Radii) -> Option<Record> {
        let frame = Frame::new(vp.n);
        let (e, rot, trans, harmonic) = irradiance(h, &frame);
        if !e.is_finite() {
            return None;
        }
        let mut r = harmonic;
        // Krivanek et al. 2005: no farther than the gradient lets E change
        // by its own size.
        for c in 0..3 {
            let g = trans[c].length();
            if g > 0.0 && e[c] > 0.0 {
                r = r.min(e[c] / g);
            }
        }
        let r = r.clamp(radii.min, radii.max);
        // Where the clamp lengthened the radius past what the gradient
        // allows, shorten the gradient instead (Krivanek et al. limit its
        // magnitude likewise): over a record's reach a R it may change E by
        // at most a E, so a record next to a close occluder cannot
        // extrapolate to a firefly.
        let mut trans = trans;
        for c in 0..3 {
            let g = trans[c].length();
            if g * r > e[c] {
                trans[c] *= if g > 0.0 { e[c] / (g * r) } else { 0.0 };
            }
        }
        let ok = |v: &[Vec3; 3]| v.iter().all(|g| g.is_finite());
        (ok(&rot) && ok(&trans)).then_some(Record {
            p: vp.p,
            n: vp.n,
            e,
            r,
            rot,
            trans,
        })
    }

    /// Ward's weight at (p, n), when the record is usable there.
    #[inline]
    fn weight(&self, p: Vec3, n: Vec3, a: f32) -> Option<f32> {
        let d = p - self.p;
        // A record in front of the point sees other surroundings
        // (Tabellion & Lamorlette 2004).
        if d.dot((n + self.n) * 0.5) < -0.05 * self.r {
            return None;
        }
        let err = d.length() / self.r + (1.0 - n.dot(self.n)).max(0.0).sqrt();
        (err < a).then(|| 1.0 / err.max(1e-6))
    }

    #[inline]
    fn extrapolate(&self, p: Vec3, n: Vec3) -> Vec3 {
        let (cross, d) = (self.n.cross(n), p - self.p);
        let mut e = self.e;
        for c in 0..3 {
            e[c] += cross.dot(self.rot[c]) + d.dot(self.trans[c]);
        }
        e.max(Vec3::ZERO)
    }
}

/// The records of a cache with their kd-tree.
pub struct RecordSet {
    pub records: Vec<Record>,
    tree: Option<ImmutableKdTree<f32, 3>>,
    /// Ward's a.
    pub a: f32,
    /// The search radius: a x the largest record radius.
    reach2: f32,
}

impl RecordSet {
    pub fn new(records: Vec<Record>, a: f32) -> RecordSet {
        let reach = records.iter().map(|r| r.r).fold(0.0f32, f32::max) * a;
        let tree = if records.is_empty() {
            None
        } else {
            let pts: Vec<[f32; 3]> = records.iter().map(|r| r.p.to_array()).collect();
            ImmutableKdTree::new_from_slice(&pts).ok()
        };
        RecordSet {
            records,
            tree,
            a,
            reach2: reach * reach,
        }
    }

    /// Interpolated irradiance at (p, n), or `None` where no record is
    /// valid. The sum runs in the tree's distance order: deterministic.
    pub fn irradiance(&self, p: Vec3, n: Vec3) -> Option<Vec3> {
        let tree = self.tree.as_ref()?;
        let found = tree
            .query(&p.to_array())
            .within::<SquaredEuclidean<f32>>(self.reach2)
            .execute();
        let (mut sum, mut wsum) = (Vec3::ZERO, 0.0f32);
        for f in &found {
            let rec = &self.records[f.item as usize];
            if let Some(w) = rec.weight(p, n, self.a) {
                sum += rec.extrapolate(p, n) * w;
                wsum += w;
            }
        }
        (wsum > 0.0).then(|| sum / wsum)
    }
}

/// Pixels of `tile` that are candidates of `level`.
pub fn candidates(tile: Tile, level: u32) -> Vec<(u32, u32)> {
    let stride = STRIDE0 >> level.min(LEVELS - 1);
    let coarser =
        |x: u32, y: u32| level > 0 && x.is_multiple_of(2 * stride) && y.is_multiple_of(2 * stride);
    let mut out = Vec::new();
    for y in tile.y0..tile.y1 {
        for x in tile.x0..tile.x1 {
            if x.is_multiple_of(stride) && y.is_multiple_of(stride) && !coarser(x, y) {
                out.push((x, y));
            }
        }
    }
    out
}

/// The first diffuse vertex seen through the centre of pixel (x, y).
fn candidate_point(scene: &Scene, s: &PmSettings, x: u32, y: u32) -> Option<VisiblePoint> {
    let pixel = y * s.camera.width + x;
    let mut rng = Stream::new(s.camera.seed, Purpose::PmCache, pixel as u64, 0);
    let mut light = Stream::new(s.camera.seed, Purpose::PmCache, pixel as u64, 1);
    let cam = scene.camera.with_lens(&s.camera.lens);
    let lens = if cam.has_aperture() {
        rng.next_2d()
    } else {
        Vec2::ZERO
    };
    let (o, d) = cam.ray(
        x as f32 + 0.5,
        y as f32 + 0.5,
        s.camera.width,
        s.camera.height,
        lens,
    );
    follow_to_diffuse(
        scene,
        o,
        d,
        s.camera.max_depth,
        &mut rng,
        Some(&mut light),
        pixel,
        None,
    )
    .1
}

/// The records that `level`'s candidates in `tile` add to `done` (the
/// records of the levels before), in pixel order.
pub fn level_records(
    scene: &Scene,
    maps: &Maps,
    s: &PmSettings,
    done: &RecordSet,
    tile: Tile,
    level: u32,
) -> Vec<Record> {
    let radii = Radii::for_image(scene, s.camera.width, s.camera.height);
    candidates(tile, level)
        .par_iter()
        .filter_map(|&(x, y)| {
            let vp = candidate_point(scene, s, x, y)?;
            if !matches!(vp.bsdf, Bsdf::Lambert(_)) || done.irradiance(vp.p, vp.n).is_some() {
                return None;
            }
            let pixel = (y * s.camera.width + x) as u64;
            let mut rng = Stream::new(s.camera.seed, Purpose::PmCache, pixel, 2);
            let h = hemisphere(scene, maps, s, &vp, &mut rng);
            Record::new(&vp, &h, radii)
        })
        .collect()
}

#[cfg(test)]
mod tests;
