//! The hashed uniform grid over the visible points (the hot path, written
//! by hand: flat arrays, no allocation per photon). Cells are twice the
//! largest radius wide, so a point's radius box overlaps at most 2x2x2
//! cells (it is put in those its sphere meets) and a photon looks in one
//! cell only. A bucket holds copies of what
//! a photon needs of its points (position, squared radius, normal, and for
//! a Lambertian point `beta * f` and region) in one run of 48-byte
//! entries, so the visible points themselves are looked up only for other
//! BSDFs (measured: the loads of each candidate's position, then of each
//! hit point's normal, from the 108-byte visible points were half the
//! photon pass; with the copies in three arrays each array's first load
//! was a miss of its own).
//!
//! Step 2 of an SPPM/PPM iteration: the grid over the visible points; step 3 queries it (docs/design.md, "The iteration, step by step").

use super::VisiblePoint;
use glam::{IVec3, Vec3};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

/// What a photon needs of a visible point, in a bucket.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Near {
    pub p: Vec3,
    /// The point's squared radius.
    pub r2: f32,
    /// The point's shading normal.
    pub n: Vec3,
    pub pixel: u32,
    /// [`VisiblePoint::diffuse_weight`], or NaN where the BSDF must be
    /// evaluated.
    pub w: Vec3,
    /// The point's index.
    pub index: u32,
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
    /// Hashed: table size - 1 (a power of two).
    mask: u32,
    /// Dense (`dims[0] > 0`): the cells along each axis from `origin`,
    /// bucket `(z dims[1] + y) dims[0] + x`, and a last, empty bucket for
    /// the cells outside. Points that lie close in space then share
    /// buckets that lie close in memory, so the build's count and fill go
    /// through memory nearly in order, not at random. (With each point's
    /// copy made once, the build went from 0.87 to 0.72 camera passes'
    /// time at 512 x 512 on one thread, medians of 3 interleaved rounds of
    /// `cargo bench -p sppm-worker --bench partial`; the photon pass the
    /// same within the rounds' spread.)
    dims: [u32; 3],
    /// `entries[starts[h]..starts[h + 1]]` are the points in bucket `h`.
    starts: Vec<u32>,
    entries: Vec<Near>,
    /// Squared radius of each point.
    pub r2: Vec<f32>,
}

/// How many queries ahead [`Grid::within_each`] loads a bucket.
const AHEAD: usize = 8;

/// Asks the CPU to bring `x`'s cache line in, without waiting for it.
#[inline(always)]
fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is a hint that reads nothing; `x` is a valid reference.
    unsafe {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        _mm_prefetch::<_MM_HINT_T0>((x as *const T).cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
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
        let hashed = (points.len() * 2).next_power_of_two().max(1);
        let origin = if points.is_empty() {
            Vec3::ZERO
        } else {
            lo - Vec3::splat(max_r)
        };
        let hi = points
            .par_iter()
            .map(|v| v.p)
            .reduce(|| Vec3::splat(f32::NEG_INFINITY), Vec3::max);
        // Dense where its cells are at most 4 times the hashed table's
        // slots (the cells of the points' bounds, one more each way for
        // rounding): 32 bytes a point at most, against the 48 of each of
        // its some 5-7 copies.
        let extent = ((hi + Vec3::splat(max_r) - origin) / cell).ceil() + Vec3::splat(2.0);
        let dense = !points.is_empty()
            && extent.is_finite()
            && (extent.x as f64) * (extent.y as f64) * (extent.z as f64) <= 4.0 * hashed as f64;
        let (dims, size) = if dense {
            let d = [extent.x as u32, extent.y as u32, extent.z as u32];
            (d, (d[0] * d[1] * d[2]) as usize)
        } else {
            ([0; 3], hashed)
        };
        let mut g = Grid {
            origin,
            inv_cell: 1.0 / cell,
            mask: hashed as u32 - 1,
            dims,
            starts: Vec::new(),
            entries: Vec::new(),
            r2,
        };
        // Count each point into the buckets of its cells, then fill.
        let atomics = |n: usize| (0..n).map(|_| AtomicU32::new(0)).collect::<Vec<_>>();
        // One more bucket, empty: the cells outside a dense grid.
        let counts = atomics(size + 2);
        g.each_cell(points, |h, _| {
            counts[h + 1].fetch_add(1, Relaxed);
        });
        let mut starts: Vec<u32> = counts.into_iter().map(AtomicU32::into_inner).collect();
        for h in 0..=size {
            starts[h + 1] += starts[h];
        }
        let fill: Vec<AtomicU32> = starts[..=size].iter().map(|&s| AtomicU32::new(s)).collect();
        let entries = atomics(starts[size] as usize);
        g.each_cell(points, |h, i| {
            entries[fill[h].fetch_add(1, Relaxed) as usize].store(i, Relaxed);
        });
        g.starts = starts;
        // Each point's copy made once, then copied into its buckets.
        let copies: Vec<Near> = points
            .par_iter()
            .enumerate()
            .map(|(i, v)| Near {
                p: v.p,
                r2: g.r2[i],
                n: v.n,
                pixel: v.pixel,
                w: v.diffuse_weight().unwrap_or(Vec3::NAN),
                index: i as u32,
            })
            .collect();
        g.entries = entries
            .into_par_iter()
            .map(|i| copies[i.into_inner() as usize])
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
            // Only the cells the point's sphere meets (of the 8 its box
            // overlaps, some 6.9 on average): in cell units, with a margin
            // for the rounding of the photon's cell and distance, so that
            // no photon within the radius misses it.
            let u = (v.p - self.origin) * self.inv_cell;
            let ru = r * self.inv_cell;
            let margin = 1e-4 * ru + 8.0 * f32::EPSILON * (u.abs().max_element() + ru + 1.0);
            let reach2 = (ru + margin) * (ru + margin);
            for z in a.z..=b.z {
                for y in a.y..=b.y {
                    for x in a.x..=b.x {
                        let c = IVec3::new(x, y, z).as_vec3();
                        let d = (c - u).max(u - (c + Vec3::ONE)).max(Vec3::ZERO);
                        if d.length_squared() > reach2 {
                            continue;
                        }
                        let h = self.bucket(IVec3::new(x, y, z)) as u32;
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

    /// The bucket of cell `c`.
    #[inline(always)]
    fn bucket(&self, c: IVec3) -> usize {
        let [dx, dy, dz] = self.dims;
        if dx == 0 {
            return hash(c, self.mask) as usize;
        }
        let inside = c.x >= 0
            && c.y >= 0
            && c.z >= 0
            && (c.x as u32) < dx
            && (c.y as u32) < dy
            && (c.z as u32) < dz;
        let size = (dx * dy * dz) as usize;
        if inside {
            ((c.z as u32 * dy + c.y as u32) * dx + c.x as u32) as usize
        } else {
            size
        }
    }

    #[inline(always)]
    fn cell_of(&self, p: Vec3) -> IVec3 {
        ((p - self.origin) * self.inv_cell).floor().as_ivec3()
    }

    /// The points whose radius box may contain `p` (a superset: check the
    /// distance).
    #[inline(always)]
    pub fn candidates(&self, p: Vec3) -> &[Near] {
        if self.entries.is_empty() {
            return &[];
        }
        let h = self.bucket(self.cell_of(p));
        &self.entries[self.starts[h] as usize..self.starts[h + 1] as usize]
    }

    /// The points within their radius of `p`, with their squared distance.
    #[inline(always)]
    pub fn within(&self, p: Vec3) -> impl Iterator<Item = (&Near, f32)> + '_ {
        self.candidates(p).iter().filter_map(move |e| {
            let d2 = (e.p - p).length_squared();
            (d2 <= e.r2).then_some((e, d2))
        })
    }

    /// Calls `f(k, point, d2)` for every point within its radius of
    /// `ps[k]`, k in order. A query's bucket bounds are prefetched 2
    /// [`AHEAD`] queries before its distance tests, and its first entry
    /// [`AHEAD`] queries before: a photon hit's two
    /// dependent misses (its bucket's start, then its entries) were some
    /// 30% of the deposit loop, and a lone hit cannot hide them behind
    /// anything (benches/HISTORY.md).
    pub fn within_each(&self, ps: &[Vec3], mut f: impl FnMut(usize, &Near, f32)) {
        if self.entries.is_empty() {
            return;
        }
        // Rings of the queries in flight: each stage reads what the one
        // before wrote AHEAD queries earlier.
        let (mut buckets, mut ranges) = ([0usize; 2 * AHEAD], [(0u32, 0u32); 2 * AHEAD]);
        let n = ps.len();
        for i in 0..n + 2 * AHEAD {
            // Stage 1: the bucket's bounds.
            if i < n {
                let h = self.bucket(self.cell_of(ps[i]));
                buckets[i % (2 * AHEAD)] = h;
                prefetch(&self.starts[h]);
            }
            // Stage 2: its first entries (bounds loaded by now).
            if let Some(k) = i.checked_sub(AHEAD).filter(|&k| k < n) {
                let h = buckets[k % (2 * AHEAD)];
                let (a, b) = (self.starts[h], self.starts[h + 1]);
                ranges[k % (2 * AHEAD)] = (a, b);
                if a < b {
                    prefetch(&self.entries[a as usize]);
                }
            }
            // Stage 3: the distances.
            if let Some(k) = i.checked_sub(2 * AHEAD).filter(|&k| k < n) {
                let (a, b) = ranges[k % (2 * AHEAD)];
                let p = ps[k];
                for e in &self.entries[a as usize..b as usize] {
                    let d2 = (e.p - p).length_squared();
                    if d2 <= e.r2 {
                        f(k, e, d2);
                    }
                }
            }
        }
    }

    /// Bytes held, for reports.
    pub fn bytes(&self) -> usize {
        (self.starts.len() + self.r2.len()) * 4 + self.entries.len() * std::mem::size_of::<Near>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bsdf::{Bsdf, Lambert};
    use crate::sampling::{Purpose, Stream};

    /// Every point within its radius of a query is among the candidates:
    /// in a dense grid, and hashed (a point far out makes the dense grid
    /// too large).
    #[test]
    fn finds_every_point_within_its_radius() {
        for far in [false, true] {
            let g = finds_every_point(far);
            assert_eq!(g.dims[0] > 0, !far, "dense: {:?}", g.dims);
        }
    }

    fn finds_every_point(far: bool) -> Grid {
        let mut rng = Stream::new(1, Purpose::Photon, 0, 0);
        let mut points: Vec<VisiblePoint> = (0..2000)
            .map(|i| VisiblePoint {
                p: Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32() * 0.1) * 10.0,
                n: Vec3::Z,
                wo: Vec3::Z,
                bsdf: Bsdf::Lambert(Lambert { albedo: Vec3::ONE }),
                ng: Vec3::Z,
                offset: 1e-4,
                beta: Vec3::ONE,
                pixel: i,
                footprint: 0.0,
            })
            .collect();
        if far {
            points[7].p = Vec3::splat(1e4);
        }
        let radii: Vec<f32> = (0..2000)
            .map(|i| 0.05 + 0.3 * ((i * 7919) % 100) as f32 / 100.0)
            .collect();
        let g = Grid::build(&points, &radii);
        // Random queries, and queries on the spheres' edges, where a point
        // is in the fewest cells (those its sphere meets).
        let edges: Vec<Vec3> = (0..5000)
            .map(|k| {
                let (i, u) = (k % points.len(), rng.next_2d());
                let d = crate::sampling::uniform_sphere(u);
                points[i].p + d * radii[i] * (1.0 - 1e-6)
            })
            .collect();
        let random: Vec<Vec3> = (0..5000)
            .map(|_| Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32() * 0.1) * 10.0)
            .collect();
        let queries: Vec<Vec3> = random.into_iter().chain(edges).collect();
        // The pipelined queries give the same points in the same order, in
        // groups shorter and longer than the pipeline.
        for group in [1, 5, 2 * AHEAD + 3, 64] {
            for qs in queries.chunks(group) {
                let mut each = Vec::new();
                g.within_each(qs, |k, e, _| each.push((k, e.index)));
                let want: Vec<(usize, u32)> = (qs.iter().enumerate())
                    .flat_map(|(k, &q)| g.within(q).map(move |(e, _)| (k, e.index)))
                    .collect();
                assert_eq!(each, want, "within_each against within, groups of {group}");
            }
        }
        for q in queries {
            let cand = g.candidates(q);
            let found: Vec<u32> = g.within(q).map(|(e, _)| e.index).collect();
            for (i, v) in points.iter().enumerate() {
                let inside = (v.p - q).length_squared() <= radii[i] * radii[i];
                // In the bucket once at most, as a copy of the point.
                let copies: Vec<&Near> = cand.iter().filter(|e| e.index == i as u32).collect();
                assert!(copies.len() <= 1, "point {i} twice");
                if inside {
                    assert_eq!(copies.len(), 1, "point {i} missed");
                }
                for e in copies {
                    let w = Vec3::ONE * std::f32::consts::FRAC_1_PI;
                    let r2 = radii[i] * radii[i];
                    let want = (v.p, r2, v.n, v.pixel, w);
                    assert_eq!((e.p, e.r2, e.n, e.pixel, e.w), want);
                }
                // `within` keeps the points inside and nothing else.
                assert_eq!(found.contains(&(i as u32)), inside, "point {i}");
            }
        }
        g
    }
}
