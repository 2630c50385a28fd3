//! The hashed uniform grid over the visible points (the hot path, written
//! by hand: flat arrays, no allocation per photon). Cells are twice the
//! largest radius wide, so a point's radius box overlaps at most 2x2x2
//! cells and a photon looks in one cell only. A bucket holds its points'
//! positions and squared radii in its own entries, so a photon's distance
//! tests read one run of memory, and beside them what a deposit needs of a
//! Lambertian point (normal, `beta * f`, region), so the visible points
//! themselves are looked up only for other BSDFs (measured: the loads of
//! each candidate's position, then of each hit point's normal, from the
//! 108-byte visible points were half the photon pass).

use super::VisiblePoint;
use glam::{IVec3, Vec3};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

/// What a photon's deposit needs of a visible point.
#[derive(Clone, Copy, Debug)]
pub struct Near {
    /// The point's shading normal.
    pub n: Vec3,
    /// [`VisiblePoint::diffuse_weight`], or NaN where the BSDF must be
    /// evaluated.
    pub w: Vec3,
    pub pixel: u32,
}

impl Near {
    /// `beta * f`, if it needs no BSDF evaluation.
    #[inline(always)]
    pub fn weight(&self) -> Option<Vec3> {
        // (NaN is the only value not equal to itself.)
        #[allow(clippy::eq_op)]
        (self.w.x == self.w.x).then_some(self.w)
    }
}

pub struct Grid {
    origin: Vec3,
    inv_cell: f32,
    /// Table size - 1 (a power of two).
    mask: u32,
    /// `entries[starts[h]..starts[h + 1]]` are the points in bucket `h`.
    starts: Vec<u32>,
    entries: Vec<u32>,
    /// `[x, y, z, r2]` of each entry's point, in the entries' order.
    keys: Vec<[f32; 4]>,
    /// What a deposit needs of each entry's point, in the entries' order.
    near: Vec<Near>,
    /// Squared radius of each point.
    pub r2: Vec<f32>,
}

#[inline(always)]
fn hash(c: IVec3, mask: u32) -> u32 {
    ((c.x as u32).wrapping_mul(73_856_093)
        ^ (c.y as u32).wrapping_mul(19_349_663)
        ^ (c.z as u32).wrapping_mul(83_492_791))
        & mask
}

impl Grid {
    /// Builds the grid of `points` with radius `radii[point.pixel]`, on
    /// the rayon pool. The points of a bucket come in no fixed order: the
    /// order of a photon's candidates only orders its deposits, whose sums
    /// are integers (`partial`), so the image does not depend on it.
    pub fn build(points: &[VisiblePoint], radii: &[f32]) -> Grid {
        let r2: Vec<f32> = points
            .par_iter()
            .map(|v| {
                let r = radii.get(v.pixel as usize).copied().unwrap_or(0.0);
                if r.is_finite() && r > 0.0 { r * r } else { 0.0 }
            })
            .collect();
        let max_r = r2.par_iter().copied().reduce(|| 0.0, f32::max).sqrt();
        let lo = points
            .par_iter()
            .map(|v| v.p)
            .reduce(|| Vec3::splat(f32::INFINITY), Vec3::min);
        let cell = (2.0 * max_r).max(f32::MIN_POSITIVE * 1e6);
        let size = (points.len() * 2).next_power_of_two().max(1);
        let mut g = Grid {
            origin: if points.is_empty() {
                Vec3::ZERO
            } else {
                lo - Vec3::splat(max_r)
            },
            inv_cell: 1.0 / cell,
            mask: size as u32 - 1,
            starts: Vec::new(),
            entries: Vec::new(),
            keys: Vec::new(),
            near: Vec::new(),
            r2,
        };
        // Count each point into the buckets of its cells, then fill.
        let atomics = |n: usize| (0..n).map(|_| AtomicU32::new(0)).collect::<Vec<_>>();
        let counts = atomics(size + 1);
        g.each_cell(points, |h, _| {
            counts[h + 1].fetch_add(1, Relaxed);
        });
        let mut starts: Vec<u32> = counts.into_iter().map(AtomicU32::into_inner).collect();
        for h in 0..size {
            starts[h + 1] += starts[h];
        }
        let fill: Vec<AtomicU32> = starts[..size].iter().map(|&s| AtomicU32::new(s)).collect();
        let entries = atomics(starts[size] as usize);
        g.each_cell(points, |h, i| {
            entries[fill[h].fetch_add(1, Relaxed) as usize].store(i, Relaxed);
        });
        g.starts = starts;
        g.entries = entries.into_iter().map(AtomicU32::into_inner).collect();
        g.keys = g
            .entries
            .par_iter()
            .map(|&i| {
                let p = points[i as usize].p;
                [p.x, p.y, p.z, g.r2[i as usize]]
            })
            .collect();
        g.near = g
            .entries
            .par_iter()
            .map(|&i| {
                let v = &points[i as usize];
                Near {
                    n: v.n,
                    w: v.diffuse_weight().unwrap_or(Vec3::NAN),
                    pixel: v.pixel,
                }
            })
            .collect();
        g
    }

    /// Calls `f(bucket, point)` for every cell each point's radius box
    /// overlaps, in parallel.
    fn each_cell(&self, points: &[VisiblePoint], f: impl Fn(usize, u32) + Sync) {
        points.par_iter().enumerate().for_each(|(i, v)| {
            if self.r2[i] == 0.0 {
                return;
            }
            let r = self.r2[i].sqrt();
            let (a, b) = (
                self.cell_of(v.p - Vec3::splat(r)),
                self.cell_of(v.p + Vec3::splat(r)),
            );
            // Two of a point's cells may hash to one bucket: it goes in
            // once, or a photon there would deposit into it twice.
            // (Rounding may stretch a box over 3 cells an axis: 27 slots.)
            let mut seen = [u32::MAX; 27];
            let mut n = 0;
            for z in a.z..=b.z {
                for y in a.y..=b.y {
                    for x in a.x..=b.x {
                        let h = hash(IVec3::new(x, y, z), self.mask);
                        if n < seen.len() {
                            if seen[..n].contains(&h) {
                                continue;
                            }
                            seen[n] = h;
                            n += 1;
                        }
                        f(h as usize, i as u32);
                    }
                }
            }
        });
    }

    #[inline(always)]
    fn cell_of(&self, p: Vec3) -> IVec3 {
        ((p - self.origin) * self.inv_cell).floor().as_ivec3()
    }

    /// The points whose radius box may contain `p` (a superset: check the
    /// distance): their `[x, y, z, r2]` and, in the same order, their
    /// indices.
    #[inline(always)]
    pub fn candidates(&self, p: Vec3) -> (&[[f32; 4]], &[u32]) {
        let range = self.bucket(p);
        (&self.keys[range.clone()], &self.entries[range])
    }

    /// The entries of `p`'s bucket.
    #[inline(always)]
    fn bucket(&self, p: Vec3) -> std::ops::Range<usize> {
        if self.entries.is_empty() {
            return 0..0;
        }
        let h = hash(self.cell_of(p), self.mask) as usize;
        self.starts[h] as usize..self.starts[h + 1] as usize
    }

    /// The points within their radius of `p`: index, what a deposit
    /// needs of it, squared distance and squared radius.
    #[inline(always)]
    pub fn within(&self, p: Vec3) -> impl Iterator<Item = (u32, &Near, f32, f32)> + '_ {
        let range = self.bucket(p);
        let (keys, ids, near) = (
            &self.keys[range.clone()],
            &self.entries[range.clone()],
            &self.near[range],
        );
        keys.iter()
            .zip(ids)
            .zip(near)
            .filter_map(move |((k, &i), near)| {
                let d2 = (Vec3::new(k[0], k[1], k[2]) - p).length_squared();
                (d2 <= k[3]).then_some((i, near, d2, k[3]))
            })
    }

    /// Bytes held, for reports.
    pub fn bytes(&self) -> usize {
        (self.starts.len() + self.entries.len() + self.r2.len()) * 4
            + self.keys.len() * 16
            + self.near.len() * std::mem::size_of::<Near>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bsdf::{Bsdf, Lambert};
    use crate::sampling::{Purpose, Stream};

    /// Every point within its radius of a query is among the candidates.
    #[test]
    fn finds_every_point_within_its_radius() {
        let mut rng = Stream::new(1, Purpose::Photon, 0, 0);
        let points: Vec<VisiblePoint> = (0..2000)
            .map(|i| VisiblePoint {
                p: Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32() * 0.1) * 10.0,
                n: Vec3::Z,
                wo: Vec3::Z,
                bsdf: Bsdf::Lambert(Lambert { albedo: Vec3::ONE }),
                ng: Vec3::Z,
                offset: 1e-4,
                beta: Vec3::ONE,
                pixel: i,
            })
            .collect();
        let radii: Vec<f32> = (0..2000)
            .map(|i| 0.05 + 0.3 * ((i * 7919) % 100) as f32 / 100.0)
            .collect();
        let g = Grid::build(&points, &radii);
        for _ in 0..5000 {
            let q = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32() * 0.1) * 10.0;
            let (keys, cand) = g.candidates(q);
            let found: Vec<u32> = g.within(q).map(|(i, _, _, _)| i).collect();
            for (i, v) in points.iter().enumerate() {
                let inside = (v.p - q).length_squared() <= radii[i] * radii[i];
                if inside {
                    assert!(cand.contains(&(i as u32)), "point {i} missed");
                }
                // Each candidate's key is its point's; `within` keeps the
                // points inside and nothing else.
                if let Some(k) = cand.iter().position(|&c| c == i as u32) {
                    assert_eq!(keys[k], [v.p.x, v.p.y, v.p.z, radii[i] * radii[i]]);
                }
                assert_eq!(found.contains(&(i as u32)), inside, "point {i}");
            }
        }
    }
}
