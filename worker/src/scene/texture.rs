//! Image textures: 8-bit RGBA texels, bilinear lookups with the glTF
//! sampler's wrap modes, sRGB decoding where the glTF specification says,
//! and `KHR_texture_transform`.

use glam::{Mat3, Vec2, Vec4};

/// How a texture's texels are encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// Base colour and emissive textures.
    Srgb,
    /// Metallic-roughness (and any other data) textures.
    Linear,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wrap {
    Repeat,
    Clamp,
    Mirror,
}

/// A decoded image with its sampler.
#[derive(Clone, Debug)]
pub struct Texture {
    pub width: u32,
    pub height: u32,
    /// Shared by every texture of the same image (only the sampler differs).
    pub rgba: std::sync::Arc<[[u8; 4]]>,
    pub wrap_s: Wrap,
    pub wrap_t: Wrap,
    pub nearest: bool,
}

/// A surface point's texture coordinates: set 0 and set 1 (TEXCOORD_0 and
/// TEXCOORD_1; zero where the mesh has no such set).
pub type Uvs = [Vec2; 2];

/// One use of a texture by a material: which one, and how its UVs map.
#[derive(Clone, Copy, Debug)]
pub struct TexRef {
    pub texture: u32,
    /// `KHR_texture_transform` as T * R * S (identity without it).
    pub transform: Mat3,
    /// The texture coordinate set it reads: 0 or 1.
    pub set: u8,
}

/// The IEC 61966-2-1 decoding curve.
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn lut() -> &'static [f32; 256] {
    static LUT: std::sync::OnceLock<[f32; 256]> = std::sync::OnceLock::new();
    LUT.get_or_init(|| std::array::from_fn(|i| srgb_to_linear(i as f32 / 255.0)))
}

fn wrap(i: i64, n: u32, mode: Wrap) -> u32 {
    let n = n as i64;
    (match mode {
        Wrap::Clamp => i.clamp(0, n - 1),
        Wrap::Repeat => i.rem_euclid(n),
        Wrap::Mirror => {
            let p = i.rem_euclid(2 * n);
            if p < n { p } else { 2 * n - 1 - p }
        }
    }) as u32
}

impl Texture {
    fn texel(&self, x: i64, y: i64, enc: Encoding) -> Vec4 {
        let x = wrap(x, self.width, self.wrap_s);
        let y = wrap(y, self.height, self.wrap_t);
        let t = self.rgba[(y * self.width + x) as usize];
        let f = |c: u8| match enc {
            Encoding::Srgb => lut()[c as usize],
            Encoding::Linear => c as f32 / 255.0,
        };
        // Alpha is always linear.
        Vec4::new(f(t[0]), f(t[1]), f(t[2]), t[3] as f32 / 255.0)
    }

    /// The filtered, decoded value at texture coordinate `uv` (glTF: origin
    /// at the image's top-left, v down).
    pub fn lookup(&self, uv: Vec2, enc: Encoding) -> Vec4 {
        let x = uv.x * self.width as f32 - 0.5;
        let y = uv.y * self.height as f32 - 0.5;
        if self.nearest {
            return self.texel((x + 0.5).floor() as i64, (y + 0.5).floor() as i64, enc);
        }
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let a = self
            .texel(x0, y0, enc)
            .lerp(self.texel(x0 + 1, y0, enc), fx);
        let b = self
            .texel(x0, y0 + 1, enc)
            .lerp(self.texel(x0 + 1, y0 + 1, enc), fx);
        a.lerp(b, fy)
    }
}

impl TexRef {
    /// Where this use reads the texture: its set's coordinates, transformed.
    pub fn uv(&self, uv: Uvs) -> Vec2 {
        self.transform.transform_point2(uv[self.set as usize])
    }
}

/// `KHR_texture_transform`'s matrix: translation * rotation * scale.
pub fn transform_matrix(offset: [f32; 2], rotation: f32, scale: [f32; 2]) -> Mat3 {
    let (s, c) = rotation.sin_cos();
    let t = Mat3::from_cols_array(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, offset[0], offset[1], 1.0]);
    // Column-major: the spec's rows (c, s, 0), (-s, c, 0).
    let r = Mat3::from_cols_array(&[c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0]);
    let sc = Mat3::from_diagonal(glam::Vec3::new(scale[0], scale[1], 1.0));
    t * r * sc
}

#[cfg(test)]
mod tests {
    use super::*;

    fn checker() -> Texture {
        Texture {
            width: 2,
            height: 2,
            rgba: vec![
                [255, 0, 0, 255],
                [0, 255, 0, 255],
                [0, 0, 255, 255],
                [255, 255, 255, 255],
            ]
            .into(),
            wrap_s: Wrap::Repeat,
            wrap_t: Wrap::Clamp,
            nearest: false,
        }
    }

    #[test]
    fn texel_centres_and_wrapping() {
        let t = checker();
        let red = t.lookup(Vec2::new(0.25, 0.25), Encoding::Linear);
        assert!((red - Vec4::new(1.0, 0.0, 0.0, 1.0)).length() < 1e-6);
        // One full period to the right is the same texel (repeat).
        let again = t.lookup(Vec2::new(1.25, 0.25), Encoding::Linear);
        assert!((again - red).length() < 1e-6);
        // Halfway between red and green.
        let mid = t.lookup(Vec2::new(0.5, 0.25), Encoding::Linear);
        assert!((mid - Vec4::new(0.5, 0.5, 0.0, 1.0)).length() < 1e-6);
    }

    #[test]
    fn srgb_decoding_matches_the_standard() {
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-6);
        assert!((srgb_to_linear(0.5) - 0.214_041).abs() < 1e-5);
    }

    #[test]
    fn texture_transform_follows_the_extension() {
        // Spec example: rotate a quarter turn, then offset.
        let m = transform_matrix([0.5, 0.0], std::f32::consts::FRAC_PI_2, [2.0, 1.0]);
        let uv = m.transform_point2(Vec2::new(1.0, 0.0));
        // S: (2, 0); R(pi/2) rows (0, 1), (-1, 0): (0, -2); T: (0.5, -2).
        assert!((uv - Vec2::new(0.5, -2.0)).length() < 1e-5, "{uv}");
    }
}
