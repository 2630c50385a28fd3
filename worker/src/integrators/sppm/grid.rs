//! The hashed uniform grid over the visible points (the hot path, written
//! by hand: flat arrays, no allocation per photon). Cells are twice the
//! largest radius wide, so a point's radius box overlaps at most 2x2x2
//! cells and a photon looks in one cell only.

use super::VisiblePoint;
use glam::{IVec3, Vec3};

pub struct Grid {
    origin: Vec3,
    inv_cell: f32,
    /// Table size - 1 (a power of two).
    mask: u32,
    /// `entries[starts[h]..starts[h + 1]]` are the points in bucket `h`.
    starts: Vec<u32>,
    entries: Vec<u32>,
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
    /// Builds the grid of `points` with radius `radii[point.pixel]`.
    pub fn build(points: &[VisiblePoint], radii: &[f32]) -> Grid {
        let r2: Vec<f32> = points
            .iter()
            .map(|v| {
                let r = radii.get(v.pixel as usize).copied().unwrap_or(0.0);
                if r.is_finite() && r > 0.0 { r * r } else { 0.0 }
            })
            .collect();
        let max_r = r2.iter().fold(0.0f32, |a, &b| a.max(b)).sqrt();
        let mut lo = Vec3::splat(f32::INFINITY);
        for v in points {
            lo = lo.min(v.p);
        }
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
            starts: vec![0; size + 1],
            entries: Vec::new(),
            r2,
        };
        // Two passes over each point's cells: count, then fill.
        for pass in 0..2 {
            let mut fill = if pass == 1 {
                g.starts.clone()
            } else {
                Vec::new()
            };
            for (i, v) in points.iter().enumerate() {
                if g.r2[i] == 0.0 {
                    continue;
                }
                let r = g.r2[i].sqrt();
                let (a, b) = (
                    g.cell_of(v.p - Vec3::splat(r)),
                    g.cell_of(v.p + Vec3::splat(r)),
                );
                for z in a.z..=b.z {
                    for y in a.y..=b.y {
                        for x in a.x..=b.x {
                            let h = hash(IVec3::new(x, y, z), g.mask) as usize;
                            if pass == 0 {
                                g.starts[h + 1] += 1;
                            } else {
                                g.entries[fill[h] as usize] = i as u32;
                                fill[h] += 1;
                            }
                        }
                    }
                }
            }
            if pass == 0 {
                for h in 0..size {
                    g.starts[h + 1] += g.starts[h];
                }
                g.entries = vec![0; g.starts[size] as usize];
            }
        }
        g
    }

    #[inline(always)]
    fn cell_of(&self, p: Vec3) -> IVec3 {
        ((p - self.origin) * self.inv_cell).floor().as_ivec3()
    }

    /// Indices of the points whose radius box may contain `p` (a superset:
    /// check the distance).
    #[inline(always)]
    pub fn candidates(&self, p: Vec3) -> &[u32] {
        if self.entries.is_empty() {
            return &[];
        }
        let h = hash(self.cell_of(p), self.mask) as usize;
        &self.entries[self.starts[h] as usize..self.starts[h + 1] as usize]
    }

    /// Bytes held, for reports.
    pub fn bytes(&self) -> usize {
        (self.starts.len() + self.entries.len() + self.r2.len()) * 4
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
            let cand = g.candidates(q);
            for (i, v) in points.iter().enumerate() {
                if (v.p - q).length_squared() <= radii[i] * radii[i] {
                    assert!(cand.contains(&(i as u32)), "point {i} missed");
                }
            }
        }
    }
}
