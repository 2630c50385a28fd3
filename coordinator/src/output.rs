//! Image output: linear-RGB float EXR (docs/scene-conventions.md, section 7) and a
//! clipped, sRGB-encoded PNG preview.

use std::path::{Path, PathBuf};

/// A linear RGB image, row-major, top row first.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<f32>,
}

/// A file or folder that could not be read, written or made.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {what}: {source}")]
pub struct FileError {
    pub path: String,
    pub what: &'static str,
    pub source: std::io::Error,
}

impl FileError {
    pub fn new(path: &Path, what: &'static str, source: std::io::Error) -> FileError {
        FileError {
            path: path.display().to_string(),
            what,
            source,
        }
    }
}

#[derive(Debug, thiserror::Error)]
#[error("{path}: cannot write: {message}")]
pub struct WriteError {
    pub path: String,
    pub message: String,
}

impl Image {
    pub fn new(width: u32, height: u32) -> Image {
        Image {
            width,
            height,
            rgb: vec![0.0; width as usize * height as usize * 3],
        }
    }

    fn pixel(&self, x: usize, y: usize) -> (f32, f32, f32) {
        let i = (y * self.width as usize + x) * 3;
        (self.rgb[i], self.rgb[i + 1], self.rgb[i + 2])
    }
}

/// The preview's path: the EXR's stem with `.png`.
pub fn preview_path(exr: &Path) -> PathBuf {
    exr.with_extension("png")
}

/// Writes `img` as a scanline FLOAT RGB EXR.
pub fn write_exr(path: &Path, img: &Image) -> Result<(), WriteError> {
    exr::prelude::write_rgb_file(path, img.width as usize, img.height as usize, |x, y| {
        img.pixel(x, y)
    })
    .map_err(|e| WriteError {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// The sRGB encoding curve (IEC 61966-2-1) after clipping to [0, 1].
pub fn srgb_encode(v: f32) -> u8 {
    let c = if v.is_finite() {
        v.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let e = if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (e * 255.0 + 0.5) as u8
}

/// Writes the PNG preview.
pub fn write_png(path: &Path, img: &Image) -> Result<(), WriteError> {
    let bytes: Vec<u8> = img.rgb.iter().map(|&v| srgb_encode(v)).collect();
    image::save_buffer(path, &bytes, img.width, img.height, image::ColorType::Rgb8).map_err(|e| {
        WriteError {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    })
}

/// Writes `img` (values in [0, 1], already display-encoded, e.g. false
/// colour) as an 8-bit PNG without the sRGB curve.
pub fn write_png_linear(path: &Path, img: &Image) -> Result<(), WriteError> {
    let bytes: Vec<u8> = img
        .rgb
        .iter()
        .map(|&v| {
            (if v.is_finite() {
                v.clamp(0.0, 1.0)
            } else {
                0.0
            } * 255.0
                + 0.5) as u8
        })
        .collect();
    image::save_buffer(path, &bytes, img.width, img.height, image::ColorType::Rgb8).map_err(|e| {
        WriteError {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_encoding_clips_and_follows_the_curve() {
        assert_eq!(srgb_encode(-1.0), 0);
        assert_eq!(srgb_encode(f32::NAN), 0);
        assert_eq!(srgb_encode(2.0), 255);
        // 1.055 * 0.5^(1/2.4) - 0.055 = 0.7354, * 255 = 187.5 + rounding.
        assert_eq!(srgb_encode(0.5), 188);
    }

    #[test]
    fn exr_round_trip_keeps_every_bit() {
        let dir = std::env::temp_dir().join(format!("sppm-output-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut img = Image::new(3, 2);
        for (i, v) in img.rgb.iter_mut().enumerate() {
            *v = i as f32 * 0.37 + 1e-3;
        }
        let path = dir.join("t.exr");
        write_exr(&path, &img).unwrap();
        write_png(&preview_path(&path), &img).unwrap();
        let back = exr::prelude::read_first_rgba_layer_from_file(
            &path,
            |res, _| vec![0f32; res.width() * res.height() * 3],
            |buf: &mut Vec<f32>, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                let i = (pos.y() * 3 + pos.x()) * 3;
                buf[i..i + 3].copy_from_slice(&[r, g, b]);
            },
        )
        .unwrap();
        assert_eq!(back.layer_data.channel_data.pixels, img.rgb);
        assert!(dir.join("t.png").exists());
        std::fs::remove_dir_all(&dir).ok();
    }
}
