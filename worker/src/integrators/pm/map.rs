//! A photon map: the photons of one kind in a kd-tree (kiddo's immutable
//! tree, built once), and the radiance estimate of Jensen's eq. 7.6:
//!
//! L(x, wo) ~ 1 / (pi r^2) sum_p f_r(x, wo, wi_p) Phi_p
//!
//! over the k photons nearest to x (r: the distance to the k-th, or the
//! largest radius when fewer lie within it), with Phi_p = power_p / N for
//! N photons emitted. Photons that arrived from behind the surface (wi_p
//! below its tangent plane) are left out of the sum but not of the count
//! that sets r, as in Jensen's book.

use super::photons::Photon;
use crate::bsdf::Bsdf;
use crate::sampling::Frame;
use glam::{DVec3, Vec3};
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use std::num::NonZeroUsize;

/// Why a map could not be built.
#[derive(Debug, thiserror::Error)]
#[error("photon map of {count} photons: the kd-tree could not be built: {message}")]
pub struct MapError {
    pub count: usize,
    pub message: String,
}

pub struct PhotonMap {
    tree: Option<ImmutableKdTree<f32, 3>>,
    photons: Vec<Photon>,
    /// 1 / photons emitted while the map was filled.
    inv_emitted: f32,
}

/// What a query at a surface point needs.
#[derive(Clone, Copy, Debug)]
pub struct Query<'a> {
    pub p: Vec3,
    /// Shading normal on the side the query looks from.
    pub n: Vec3,
    /// The scene has shading normals: the photons' power is over |wi.ng|
    /// where each landed, and a query weighs each by |wi.n|, the cosine the
    /// path tracer's side of the equation integrates (for a flat surface
    /// the two cancel; `VisiblePoint::photon_weight` says why).
    pub shaded: bool,
    /// Direction back along the path (world).
    pub wo: Vec3,
    pub bsdf: &'a Bsdf,
}

impl PhotonMap {
    /// A map of `photons`, from `emitted` photons shot.
    pub fn build(photons: Vec<Photon>, emitted: u64) -> Result<PhotonMap, MapError> {
        let tree = if photons.is_empty() {
            None
        } else {
            let points: Vec<[f32; 3]> = photons.iter().map(|p| p.p.to_array()).collect();
            Some(
                ImmutableKdTree::new_from_slice(&points).map_err(|e| MapError {
                    count: photons.len(),
                    message: format!("{e:?}"),
                })?,
            )
        };
        Ok(PhotonMap {
            tree,
            photons,
            inv_emitted: if emitted > 0 {
                (1.0 / emitted as f64) as f32
            } else {
                0.0
            },
        })
    }

    pub fn len(&self) -> usize {
        self.photons.len()
    }

    pub fn is_empty(&self) -> bool {
        self.photons.is_empty()
    }

    /// Bytes held: the photons, the tree's points and item indices (and
    /// its stems, counted as one split value per 32-point leaf).
    pub fn memory_bytes(&self) -> usize {
        let n = self.photons.len();
        n * std::mem::size_of::<Photon>() + n * (12 + 4) + n.div_ceil(32) * 4
    }

    /// Reflected radiance at `q` from the `k` nearest photons within
    /// `max_r2` (squared).
    pub fn radiance(&self, q: &Query, k: usize, max_r2: f32) -> Vec3 {
        let Some(tree) = &self.tree else {
            return Vec3::ZERO;
        };
        let Some(k) = NonZeroUsize::new(k) else {
            return Vec3::ZERO;
        };
        let found = tree
            .query(&q.p.to_array())
            .nearest_n::<SquaredEuclidean<f32>>(k)
            .within(max_r2)
            .execute();
        if found.is_empty() {
            return Vec3::ZERO;
        }
        // With k found, the disk is the k-th photon's distance and that
        // photon sits on its edge: given r_k the other k - 1 are spread
        // over the disk, so (k - 1) / (pi r_k^2) is the density's unbiased
        // estimate where k / (pi r_k^2) (Jensen 1996, eq. 7) is k / (k - 1)
        // too high, 1% at k = 100. The k-th photon is left out of the sum.
        let (r2, inside) = if found.len() == k.get() {
            (
                found[found.len() - 1].distance.max(f32::MIN_POSITIVE),
                &found[..found.len() - 1],
            )
        } else {
            (max_r2, &found[..])
        };
        let frame = Frame::new(q.n);
        let wo = frame.to_local(q.wo);
        let mut sum = DVec3::ZERO;
        for r in inside {
            let ph = &self.photons[r.item as usize];
            let wi = frame.to_local(ph.wi);
            if wi.z <= 0.0 {
                continue; // arrived from behind the surface
            }
            let shade = if q.shaded { wi.z } else { 1.0 };
            sum += (q.bsdf.eval(wo, wi) * ph.power * shade).as_dvec3();
        }
        (sum * (self.inv_emitted as f64 / (std::f64::consts::PI * r2 as f64))).as_vec3()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bsdf::Lambert;
    use crate::sampling::{Purpose, Stream};

    /// Photons spread uniformly over a unit square with total flux Phi give
    /// irradiance Phi / area; a white Lambertian surface reflects E / pi.
    #[test]
    fn uniform_photons_give_the_irradiance() {
        let n = 200_000u64;
        let mut rng = Stream::new(1, Purpose::PmPhoton, 0, 0);
        let photons: Vec<Photon> = (0..n)
            .map(|_| Photon {
                p: Vec3::new(rng.next_f32(), rng.next_f32(), 0.0),
                wi: Vec3::new(0.3, 0.1, 0.9).normalize(),
                power: Vec3::splat(2.0), // 2 W in all, whatever n
            })
            .collect();
        // One photon in four from behind: counted for r, not summed.
        let mut all = photons.clone();
        for ph in all.iter_mut().step_by(4) {
            ph.wi.z = -ph.wi.z;
        }
        let bsdf = Bsdf::Lambert(Lambert { albedo: Vec3::ONE });
        let map = PhotonMap::build(photons, n).unwrap();
        let map_back = PhotonMap::build(all, n).unwrap();
        let q = Query {
            p: Vec3::new(0.5, 0.5, 0.0),
            n: Vec3::Z,
            shaded: false,
            wo: Vec3::Z,
            bsdf: &bsdf,
        };
        let expect = 2.0 / std::f32::consts::PI;
        let l = map.radiance(&q, 400, 0.01);
        // 400 photons: a relative standard deviation of 1 / sqrt(400) = 5%.
        assert!((l.x / expect - 1.0).abs() < 0.15, "{l} vs {expect}");
        let lb = map_back.radiance(&q, 400, 0.01);
        assert!((lb.x / (0.75 * expect) - 1.0).abs() < 0.15, "{lb}");
        // Fewer photons than k within the largest radius: that radius.
        let sparse = map.radiance(&q, 1_000_000, 1e-4);
        assert!((sparse.x / expect - 1.0).abs() < 0.25, "{sparse}");
        // An empty map and k = 0 are black.
        let empty = PhotonMap::build(Vec::new(), 0).unwrap();
        assert_eq!(empty.radiance(&q, 10, 1.0), Vec3::ZERO);
        assert_eq!(map.radiance(&q, 0, 1.0), Vec3::ZERO);
    }

    /// The k-nearest estimate is unbiased for uniform photons even at a
    /// small k: the mean of 4,000 estimates with k = 5 at points spread
    /// over the square's middle is E / pi within 4 of their standard
    /// errors (the spread of the estimates, measured here; about 1%),
    /// where k / (pi r_k^2) would be 5/4 of it.
    #[test]
    fn the_nearest_neighbour_estimate_is_unbiased_at_small_k() {
        let n = 200_000u64;
        let mut rng = Stream::new(2, Purpose::PmPhoton, 0, 0);
        let photons: Vec<Photon> = (0..n)
            .map(|_| Photon {
                p: Vec3::new(rng.next_f32(), rng.next_f32(), 0.0),
                wi: Vec3::Z,
                power: Vec3::splat(2.0),
            })
            .collect();
        let map = PhotonMap::build(photons, n).unwrap();
        let bsdf = Bsdf::Lambert(Lambert { albedo: Vec3::ONE });
        let expect = 2.0 / std::f64::consts::PI;
        let mut q_rng = Stream::new(2, Purpose::PmPhoton, 1, 0);
        let estimates: Vec<f64> = (0..4000)
            .map(|_| {
                let q = Query {
                    p: Vec3::new(
                        0.2 + 0.6 * q_rng.next_f32(),
                        0.2 + 0.6 * q_rng.next_f32(),
                        0.0,
                    ),
                    n: Vec3::Z,
                    shaded: false,
                    wo: Vec3::Z,
                    bsdf: &bsdf,
                };
                map.radiance(&q, 5, 0.01).x as f64
            })
            .collect();
        let m = estimates.iter().sum::<f64>() / estimates.len() as f64;
        let var =
            estimates.iter().map(|e| (e - m).powi(2)).sum::<f64>() / (estimates.len() - 1) as f64;
        let se = (var / estimates.len() as f64).sqrt();
        assert!(
            (m - expect).abs() < 4.0 * se && 4.0 * se < 0.05 * expect,
            "mean {m} vs {expect} (se {se})"
        );
    }
}
