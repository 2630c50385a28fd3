//! Visible points on the wire, for the divided camera pass
//! (`IterationReply.points`, `SharedPoints.rows`): each worker traces the
//! points of its own rows and the others receive them, so the encoding
//! keeps every f32 the photon pass reads as its bits: a grid built from
//! points received deposits what the grid of points traced here does, and
//! the image is the same bytes. The coordinator passes these bytes on
//! without reading them.
//!
//! Layout, all little-endian, in one zstd frame: per point, a tag (u8: 0
//! Lambert, 1 mirror, 2 dielectric, 3 PBR, 4 [`DIFFUSE`]), the pixel
//! (u32), then for tag 4 `p`, `n`, the weight `w` (3 f32 each) and
//! `footprint` (f32); for the others `p`, `n`, `ng`, `wo`, `beta`,
//! `offset`, `footprint` and the BSDF's parameters (Lambert: albedo;
//! mirror: colour; dielectric: eta, thin as u8; PBR: base, metallic,
//! alpha, f0, f90).

use crate::bsdf::{Bsdf, Dielectric, Lambert, Mirror, Pbr};
use crate::integrators::sppm::VisiblePoint;
use glam::Vec3;

/// zstd's level: the fastest. Points are mostly f32 noise in their low
/// bits; level 1 takes most of what zstd can take (measured in
/// BENCHMARKS.md, "The divided camera pass").
const LEVEL: i32 = 1;

/// Why received points were refused; becomes `INVALID_ARGUMENT`.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PointsError {
    #[error("visible points of rows [{0}, +{1}): not a zstd frame ({2})")]
    Frame(u32, u32, String),
    #[error("visible points of rows [{0}, +{1}): the bytes end inside point {2}")]
    Truncated(u32, u32, usize),
    #[error("visible points of rows [{0}, +{1}): point {2} has BSDF tag {3}, not 0-3")]
    Tag(u32, u32, usize, u8),
    #[error(
        "visible points of rows [{0}, +{1}): point {2} is of pixel {3}, outside those rows, before the point before, or one more than the iteration's eye rays of its pixel"
    )]
    Pixel(u32, u32, usize, u32),
    #[error(
        "visible points of rows [{0}, +{1}): point {2} has a position, direction or weight that is not finite"
    )]
    NotFinite(u32, u32, usize),
    #[error(
        "visible points: rows [{0}, +{1}) overlap rows before them or leave rows before them out (the image has {2} rows)"
    )]
    Rows(u32, u32, u32),
    #[error(
        "visible points: the rows sent and this worker's own end at row {0}, not at the image's {1}"
    )]
    Short(u32, u32),
}

fn put(out: &mut Vec<u8>, v: Vec3) {
    for x in v.to_array() {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

/// `points` (all of pixels in rows traced by this worker), encoded.
pub fn encode(points: &[VisiblePoint]) -> Vec<u8> {
    encode_at(points, LEVEL)
}

/// [`encode`] at zstd level `level`.
pub fn encode_at(points: &[VisiblePoint], level: i32) -> Vec<u8> {
    let mut raw = Vec::with_capacity(points.len() * 48);
    for v in points {
        if let Some(w) = v.diffuse_weight() {
            // What the photon pass reads of a point that needs no BSDF.
            raw.push(DIFFUSE);
            raw.extend_from_slice(&v.pixel.to_le_bytes());
            for x in [v.p, v.n, w] {
                put(&mut raw, x);
            }
            raw.extend_from_slice(&v.footprint.to_le_bytes());
            continue;
        }
        raw.push(match v.bsdf {
            Bsdf::Lambert(_) => 0,
            Bsdf::Mirror(_) => 1,
            Bsdf::Dielectric(_) => 2,
            Bsdf::Pbr(_) => 3,
        });
        raw.extend_from_slice(&v.pixel.to_le_bytes());
        for x in [v.p, v.n, v.ng, v.wo, v.beta] {
            put(&mut raw, x);
        }
        raw.extend_from_slice(&v.offset.to_le_bytes());
        raw.extend_from_slice(&v.footprint.to_le_bytes());
        match v.bsdf {
            Bsdf::Lambert(l) => put(&mut raw, l.albedo),
            Bsdf::Mirror(m) => put(&mut raw, m.color),
            Bsdf::Dielectric(d) => {
                raw.extend_from_slice(&d.eta.to_le_bytes());
                raw.push(d.thin as u8);
            }
            Bsdf::Pbr(b) => {
                put(&mut raw, b.base);
                raw.extend_from_slice(&b.metallic.to_le_bytes());
                raw.extend_from_slice(&b.alpha.to_le_bytes());
                put(&mut raw, b.f0_dielectric);
                raw.extend_from_slice(&b.f90_dielectric.to_le_bytes());
            }
        }
    }
    zstd::bulk::compress(&raw, level).expect("zstd compresses into a growing buffer")
}

/// The tag of a point whose BSDF needs no evaluation
/// ([`VisiblePoint::diffuse_weight`] is `Some(w)`): only its pixel, `p`,
/// `n`, `w` and footprint are sent, 45 bytes where a point is 106. It
/// comes back as a Lambertian point with `ng = wo = n`, `beta = w` and
/// albedo pi, whose `diffuse_weight` is `w` bit for bit (pi times 1/pi
/// rounds to 1 in f32); its `offset` is 0. The photon pass reads nothing
/// else of such a point (its grid entry holds `w`).
const DIFFUSE: u8 = 4;

/// Reads a little-endian stream, failing at its end.
struct Reader<'a>(&'a [u8]);

impl Reader<'_> {
    fn bytes<const N: usize>(&mut self) -> Option<[u8; N]> {
        let (head, rest) = self.0.split_first_chunk::<N>()?;
        self.0 = rest;
        Some(*head)
    }
    fn f32(&mut self) -> Option<f32> {
        self.bytes::<4>().map(f32::from_le_bytes)
    }
    fn vec3(&mut self) -> Option<Vec3> {
        Some(Vec3::new(self.f32()?, self.f32()?, self.f32()?))
    }
}

/// The points of rows `[first, first + rows)` of an image `width` wide,
/// checked: each of a pixel of those rows, in pixel order, at most
/// `per_pixel` (the iteration's eye rays) of a pixel, with a finite
/// position, normals, direction and weight (what the camera pass keeps).
/// The decompressed size is bounded by the rows' pixels (a point is at
/// most 106 bytes, and a pixel has at most `per_pixel`).
pub fn decode(
    first: u32,
    rows: u32,
    (width, per_pixel): (u32, u32),
    bytes: &[u8],
) -> Result<Vec<VisiblePoint>, PointsError> {
    let pixels = rows as usize * width as usize * per_pixel.max(1) as usize;
    let raw = zstd::bulk::decompress(bytes, pixels * 106 + 64)
        .map_err(|e| PointsError::Frame(first, rows, e.to_string()))?;
    let (lo, hi) = (
        first as u64 * width as u64,
        (first as u64 + rows as u64) * width as u64,
    );
    let mut r = Reader(&raw);
    let mut out = Vec::new();
    // The pixel of the point before, and how many of its points came.
    let mut last: Option<(u32, u32)> = None;
    while !r.0.is_empty() {
        let i = out.len();
        let cut = PointsError::Truncated(first, rows, i);
        let v = read_point(&mut r).ok_or(cut)?;
        let v = v.map_err(|tag| PointsError::Tag(first, rows, i, tag))?;
        let px = v.pixel as u64;
        let count = match last {
            Some((l, n)) if l == v.pixel => n + 1,
            Some((l, _)) if v.pixel < l => u32::MAX,
            _ => 1,
        };
        if px < lo || px >= hi || count > per_pixel.max(1) {
            return Err(PointsError::Pixel(first, rows, i, v.pixel));
        }
        let finite = [v.p, v.n, v.ng, v.wo, v.beta].iter().all(|x| x.is_finite());
        if !finite {
            return Err(PointsError::NotFinite(first, rows, i));
        }
        last = Some((v.pixel, count));
        out.push(v);
    }
    Ok(out)
}

/// One point; `None` at the end of the bytes, `Some(Err(tag))` for an
/// unknown BSDF.
fn read_point(r: &mut Reader) -> Option<Result<VisiblePoint, u8>> {
    let tag = r.bytes::<1>()?[0];
    let pixel = u32::from_le_bytes(r.bytes::<4>()?);
    if tag == DIFFUSE {
        let (p, n, w, footprint) = (r.vec3()?, r.vec3()?, r.vec3()?, r.f32()?);
        let albedo = Vec3::splat(std::f32::consts::PI);
        return Some(Ok(VisiblePoint {
            p,
            n,
            wo: n,
            bsdf: Bsdf::Lambert(Lambert { albedo }),
            ng: n,
            offset: 0.0,
            beta: w,
            pixel,
            footprint,
        }));
    }
    let (p, n, ng, wo, beta) = (r.vec3()?, r.vec3()?, r.vec3()?, r.vec3()?, r.vec3()?);
    let (offset, footprint) = (r.f32()?, r.f32()?);
    let bsdf = match tag {
        0 => Bsdf::Lambert(Lambert { albedo: r.vec3()? }),
        1 => Bsdf::Mirror(Mirror { color: r.vec3()? }),
        2 => Bsdf::Dielectric(Dielectric {
            eta: r.f32()?,
            thin: r.bytes::<1>()?[0] != 0,
        }),
        3 => Bsdf::Pbr(Pbr {
            base: r.vec3()?,
            metallic: r.f32()?,
            alpha: r.f32()?,
            f0_dielectric: r.vec3()?,
            f90_dielectric: r.f32()?,
        }),
        tag => return Some(Err(tag)),
    };
    Some(Ok(VisiblePoint {
        p,
        n,
        wo,
        bsdf,
        ng,
        offset,
        beta,
        pixel,
        footprint,
    }))
}

/// The whole image's points in pixel order: `own` (rows `own_rows`) and
/// the rows received (`(first, rows, bytes)`, in increasing order, which
/// may include `own_rows` again: then `own` is used), which together must
/// cover the image's `height` rows exactly once; a pixel has at most
/// `per_pixel` points.
pub fn assemble(
    own: Vec<VisiblePoint>,
    own_rows: std::ops::Range<u32>,
    received: &[(u32, u32, &[u8])],
    (width, height, per_pixel): (u32, u32, u32),
) -> Result<Vec<VisiblePoint>, PointsError> {
    let mut parts: Vec<(u32, u32, Option<&[u8]>)> = received
        .iter()
        .filter(|r| (r.0, r.0 + r.1) != (own_rows.start, own_rows.end))
        .map(|&(f, n, b)| (f, n, Some(b)))
        .collect();
    parts.push((own_rows.start, own_rows.end - own_rows.start, None));
    parts.sort_by_key(|p| p.0);
    let mut at = 0u32;
    let mut own = Some(own);
    let mut decoded = Vec::with_capacity(parts.len());
    for &(first, rows, _) in &parts {
        if first != at || first.checked_add(rows).is_none_or(|e| e > height) {
            return Err(PointsError::Rows(first, rows, height));
        }
        at = first + rows;
    }
    if at != height {
        return Err(PointsError::Short(at, height));
    }
    // Decoded apart (rayon), then laid end to end in row order.
    use rayon::prelude::*;
    parts
        .par_iter()
        .map(|&(first, rows, b)| match b {
            Some(b) => decode(first, rows, (width, per_pixel), b).map(Some),
            None => Ok(None),
        })
        .collect_into_vec(&mut decoded);
    let mut all = Vec::new();
    for d in decoded {
        match d? {
            Some(v) => all.extend(v),
            None => all.extend(own.take().unwrap_or_default()),
        }
    }
    Ok(all)
}

#[cfg(test)]
#[path = "tests_points.rs"]
mod tests;
