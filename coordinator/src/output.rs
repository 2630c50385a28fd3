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

    /// The image of `s` x `s` blocks' means (PPM's strata to pixels); the
    /// sides must be multiples of `s`. Each mean is summed in f64, in a
    /// fixed order, so the same image gives the same bits.
    pub fn mean_of_blocks(self, s: u32) -> Image {
        if s <= 1 {
            return self;
        }
        use rayon::prelude::*;
        let (w, h) = (self.width / s, self.height / s);
        let mut out = Image::new(w, h);
        let (s, row) = (s as usize, self.width as usize * 3);
        let scale = 1.0 / (s * s) as f64;
        out.rgb
            .par_chunks_mut(w as usize * 3)
            .enumerate()
            .for_each(|(y, out_row)| {
                for (x, px) in out_row.chunks_mut(3).enumerate() {
                    let mut sum = [0f64; 3];
                    for dy in 0..s {
                        let at = (y * s + dy) * row + x * s * 3;
                        for v in self.rgb[at..at + s * 3].chunks(3) {
                            (0..3).for_each(|c| sum[c] += v[c] as f64);
                        }
                    }
                    (0..3).for_each(|c| px[c] = (sum[c] * scale) as f32);
                }
            });
        out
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

/// Writes `img` as a FLOAT RGB EXR (the exr crate's default encoding: RLE
/// in 64 x 64 tiles). On one thread: the crate's parallel writer puts the
/// tiles in the file in the order they finish compressing (line order
/// "unspecified"), so the same image gave other bytes from run to run
/// once it had more than a few tiles (seen at 512 x 512 on 2 cores). The
/// files written at once ([`write_all`]) keep the cores busy instead.
pub fn write_exr(path: &Path, img: &Image) -> Result<(), WriteError> {
    use exr::prelude::*;
    let (w, h) = (img.width as usize, img.height as usize);
    let channels = SpecificChannels::rgb(|Vec2(x, y)| img.pixel(x, y));
    let written = Image::from_channels((w, h), channels)
        .write()
        .non_parallel()
        .to_file(path);
    written.map_err(|e| exr_error(path, e))
}

fn exr_error(path: &Path, e: exr::error::Error) -> WriteError {
    WriteError {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// One channel of `width` x `height` values, row-major, top row first (a
/// depth).
#[derive(Clone, Debug, PartialEq)]
pub struct Plane {
    pub width: u32,
    pub height: u32,
    pub v: Vec<f32>,
}

/// Writes `plane` as a FLOAT EXR of one channel, `Y` (what viewers and
/// Blender read as a grey image), encoded as [`write_exr`] does.
pub fn write_exr_plane(path: &Path, plane: &Plane) -> Result<(), WriteError> {
    use exr::prelude::*;
    let (w, h) = (plane.width as usize, plane.height as usize);
    let channels = SpecificChannels::build()
        .with_channel("Y")
        .with_pixel_fn(|Vec2(x, y)| (plane.v[y * w + x],));
    let written = Image::from_channels((w, h), channels)
        .write()
        .non_parallel()
        .to_file(path);
    written.map_err(|e| exr_error(path, e))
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

/// `img` as 8-bit RGB: through the sRGB curve (the preview), or as it is
/// (values in [0, 1] already display-encoded, e.g. false colour).
fn display_bytes(img: &Image, srgb: bool) -> Vec<u8> {
    use rayon::prelude::*;
    let linear = |v: f32| {
        (if v.is_finite() {
            v.clamp(0.0, 1.0)
        } else {
            0.0
        } * 255.0
            + 0.5) as u8
    };
    img.rgb
        .par_iter()
        .map(|&v| if srgb { srgb_encode(v) } else { linear(v) })
        .collect()
}

fn save_png(path: &Path, img: &Image, srgb: bool) -> Result<(), WriteError> {
    let bytes = display_bytes(img, srgb);
    // By the format, not the name: a snapshot is written under a `.tmp` one.
    image::save_buffer_with_format(
        path,
        &bytes,
        img.width,
        img.height,
        image::ColorType::Rgb8,
        image::ImageFormat::Png,
    )
    .map_err(|e| WriteError {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// Writes the PNG preview.
pub fn write_png(path: &Path, img: &Image) -> Result<(), WriteError> {
    save_png(path, img, true)
}

/// Writes `img` (values in [0, 1], already display-encoded, e.g. false
/// colour) as an 8-bit PNG without the sRGB curve.
pub fn write_png_linear(path: &Path, img: &Image) -> Result<(), WriteError> {
    save_png(path, img, false)
}

/// The PNG file of `img`, in memory: as the preview (`srgb`) or as
/// [`write_png_linear`] writes it.
pub fn png_bytes(img: &Image, srgb: bool) -> Vec<u8> {
    use image::ImageEncoder;
    let bytes = display_bytes(img, srgb);
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(
            &bytes,
            img.width,
            img.height,
            image::ExtendedColorType::Rgb8,
        )
        .expect("encoding a PNG in memory does not fail");
    out
}

/// Writes every file of `files` (path, what to write) at once, each on a
/// thread of the rayon pool; an error, if any file failed. Each file is
/// written beside its path under a name of its own and then renamed over
/// it, so whoever reads a snapshot while the next is written (Blender's
/// add-on, an image viewer) reads a whole file, the last or the one
/// before.
pub fn write_all(files: Vec<(PathBuf, Written)>) -> Result<(), WriteError> {
    use rayon::prelude::*;
    files
        .into_par_iter()
        .map(|(path, what)| {
            let failed = |e: std::io::Error| WriteError {
                path: path.display().to_string(),
                message: e.to_string(),
            };
            let (tmp, file) = temporary_beside(&path).map_err(failed)?;
            drop(file);
            let written = match &what {
                Written::Exr(img) => write_exr(&tmp, img),
                Written::ExrPlane(p) => write_exr_plane(&tmp, p),
                Written::Png(img) => write_png(&tmp, img),
                Written::PngLinear(img) => write_png_linear(&tmp, img),
            };
            let renamed = written.and_then(|()| std::fs::rename(&tmp, &path).map_err(failed));
            if renamed.is_err() {
                std::fs::remove_file(&tmp).ok();
            }
            // The error names the file asked for, not the temporary one.
            renamed.map_err(|e| WriteError {
                path: path.display().to_string(),
                ..e
            })
        })
        .collect()
}

/// A new file beside `path`, `NAME.sppm-PID-N.tmp` (created, never one that
/// is there), and its name: where a file is written before it is renamed
/// over `path`.
pub fn temporary_beside(path: &Path) -> std::io::Result<(PathBuf, std::fs::File)> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut n = 0u32;
    loop {
        let tmp = path.with_file_name(format!("{name}.sppm-{}-{n}.tmp", std::process::id()));
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
        {
            Ok(f) => return Ok((tmp, f)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && n < 1000 => n += 1,
            Err(e) => return Err(e),
        }
    }
}

/// What [`write_all`] writes to a path.
pub enum Written {
    Exr(std::sync::Arc<Image>),
    /// One channel (`Y`).
    ExrPlane(std::sync::Arc<Plane>),
    /// The sRGB-encoded preview.
    Png(std::sync::Arc<Image>),
    /// Already display-encoded values (false colour).
    PngLinear(std::sync::Arc<Image>),
}

/// An EXR and its PNG preview, as [`write_all`] takes them.
pub fn image_files(out: &Path, img: Image) -> Vec<(PathBuf, Written)> {
    let img = std::sync::Arc::new(img);
    vec![
        (out.to_path_buf(), Written::Exr(img.clone())),
        (preview_path(out), Written::Png(img)),
    ]
}

/// Snapshots written on a thread of their own while the render goes on:
/// the workers trace the next iteration meanwhile, where they would wait
/// for the files (an EXR and a PNG of 512 x 512 take tens of ms, all of it
/// time a core of the machine would idle). One write at a time, in
/// order, so two snapshots never write the same file at once.
#[derive(Default)]
pub struct Background {
    writing: Option<std::thread::JoinHandle<Result<(), WriteError>>>,
}

impl Background {
    /// Starts writing `files` once the write before has ended; that
    /// write's error, if it failed.
    pub fn write(&mut self, files: Vec<(PathBuf, Written)>) -> Result<(), WriteError> {
        let before = self.finish();
        self.writing = Some(std::thread::spawn(move || write_all(files)));
        before
    }

    /// Waits for the write in progress; its error, if it failed.
    pub fn finish(&mut self) -> Result<(), WriteError> {
        match self.writing.take().map(std::thread::JoinHandle::join) {
            None | Some(Ok(Ok(()))) => Ok(()),
            Some(Ok(Err(e))) => Err(e),
            Some(Err(_)) => Err(WriteError {
                path: "a snapshot".into(),
                message: "the thread writing it panicked".into(),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_block_s_mean_is_its_pixel() {
        // 4 x 2 regions, 2 x 2 a pixel: pixel 0 holds regions 0, 1, 4, 5.
        let mut img = Image::new(4, 2);
        for (i, v) in img.rgb.iter_mut().enumerate() {
            *v = i as f32;
        }
        let out = img.clone().mean_of_blocks(2);
        assert_eq!((out.width, out.height), (2, 1));
        let mean = |regions: [usize; 4], c: usize| {
            regions.iter().map(|&r| (r * 3 + c) as f32).sum::<f32>() / 4.0
        };
        for c in 0..3 {
            assert_eq!(out.rgb[c], mean([0, 1, 4, 5], c));
            assert_eq!(out.rgb[3 + c], mean([2, 3, 6, 7], c));
        }
        assert_eq!(img.clone().mean_of_blocks(1), img);
    }

    #[test]
    fn srgb_encoding_clips_and_follows_the_curve() {
        assert_eq!(srgb_encode(-1.0), 0);
        assert_eq!(srgb_encode(f32::NAN), 0);
        assert_eq!(srgb_encode(2.0), 255);
        // 1.055 * 0.5^(1/2.4) - 0.055 = 0.7354, * 255 = 187.5 + rounding.
        assert_eq!(srgb_encode(0.5), 188);
    }

    /// The same image gives the same file, however many tiles it has: the
    /// exr crate's parallel writer put its 256 tiles in the order they
    /// finished compressing, so two writes of this image differed.
    #[test]
    fn an_image_of_many_tiles_is_written_to_the_same_bytes() {
        let dir = std::env::temp_dir().join(format!("sppm-tiles-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut img = Image::new(1024, 1024);
        // Noise of varying run lengths, so tiles compress at varying speeds.
        let mut x = 0x9E37_79B9_u32;
        for (i, v) in img.rgb.iter_mut().enumerate() {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            *v = if (i / 3) % 1024 < (x % 1024) as usize {
                0.5
            } else {
                x as f32 * 1e-9
            };
        }
        let files: Vec<_> = (0..4)
            .map(|k| {
                (
                    dir.join(format!("t{k}.exr")),
                    Written::Exr(std::sync::Arc::new(img.clone())),
                )
            })
            .collect();
        write_all(files).unwrap();
        let first = std::fs::read(dir.join("t0.exr")).unwrap();
        for k in 1..4 {
            let other = std::fs::read(dir.join(format!("t{k}.exr"))).unwrap();
            assert!(first == other, "t{k}.exr differs from t0.exr");
        }
        std::fs::remove_dir_all(&dir).ok();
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
