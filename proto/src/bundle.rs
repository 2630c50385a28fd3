//! A scene on the wire: the glTF file plus every external buffer and image it
//! names, so that a worker on another machine needs no files of its own.
//!
//! A scene may come from anywhere (a download, a shared folder), so what it
//! names is read only if it is a regular file inside the scene's own folder
//! (after percent-decoding and following symbolic links), never a device, a
//! FIFO or `../../etc/hostname`, and the files together are at most
//! [`MAX_SCENE_BYTES`].

use std::io::Read;
use std::path::{Path, PathBuf};

use crate::pb::{SceneBundle, SceneFile};

/// The most bytes a scene's files may hold together: what one gRPC message
/// carries to a worker, less room for the rest of the message.
pub const MAX_SCENE_BYTES: u64 = crate::MAX_MESSAGE_BYTES as u64 - (1 << 20);

/// Why a scene could not be packed; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum BundleError {
    #[error("{path}: cannot read: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: not a valid glTF file: {message}")]
    Parse { path: String, message: String },
    #[error("{path}: {what} URI {uri:?} refers to {file}, which cannot be read: {source}")]
    Reference {
        path: String,
        what: &'static str,
        uri: String,
        file: String,
        source: std::io::Error,
    },
    #[error("{path}: {what} URI {uri:?} {why}")]
    Refused {
        path: String,
        what: &'static str,
        uri: String,
        why: String,
    },
    #[error(
        "{path}: the scene's files hold more than {MAX_SCENE_BYTES} bytes (the most a scene may have: one gRPC message)"
    )]
    TooLarge { path: String },
}

impl SceneBundle {
    /// Reads the glTF (or GLB) at `path` and every external file it refers to.
    pub fn from_path(path: &Path) -> Result<Self, BundleError> {
        let name = path.display().to_string();
        let read_error = |source| BundleError::Read {
            path: name.clone(),
            source,
        };
        let mut budget = MAX_SCENE_BYTES;
        let main = read_bounded(path, &mut budget)
            .map_err(read_error)?
            .ok_or_else(|| BundleError::TooLarge { path: name.clone() })?;
        let gltf =
            gltf::Gltf::from_slice_without_validation(&main).map_err(|e| BundleError::Parse {
                path: name.clone(),
                message: e.to_string(),
            })?;
        // The URIs from the JSON itself: the document's accessors assume a
        // validated file (`image.source()` panicked on `images: [{}]`).
        let json = gltf.document.as_json();
        check_images(json).map_err(|message| BundleError::Parse {
            path: name.clone(),
            message,
        })?;
        let uris = (json
            .buffers
            .iter()
            .filter_map(|b| b.uri.as_ref())
            .map(|u| ("buffer", u)))
        .chain((json.images.iter().filter_map(|i| i.uri.as_ref())).map(|u| ("image", u)));
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        // The folder as the files' canonical paths must start, once.
        let root = match base.as_os_str().is_empty() {
            true => Path::new("."),
            false => base.as_path(),
        }
        .canonicalize()
        .map_err(read_error)?;
        let mut files: Vec<SceneFile> = Vec::new();
        for (what, uri) in uris {
            if uri.starts_with("data:") || files.iter().any(|f| &f.uri == uri) {
                continue;
            }
            let refused = |why: String| BundleError::Refused {
                path: name.clone(),
                what,
                uri: uri.clone(),
                why,
            };
            let file = resolve_uri(&base, uri).map_err(refused)?;
            let unreadable = |source| BundleError::Reference {
                path: name.clone(),
                what,
                uri: uri.clone(),
                file: file.display().to_string(),
                source,
            };
            inside(&root, &file).map_err(unreadable)?.map_err(refused)?;
            let data = read_bounded(&file, &mut budget)
                .map_err(unreadable)?
                .ok_or_else(|| BundleError::TooLarge { path: name.clone() })?;
            files.push(SceneFile {
                uri: uri.clone(),
                data: data.into(),
            });
        }
        files.sort_by(|a, b| a.uri.cmp(&b.uri));
        Ok(SceneBundle {
            main_name: name,
            main: main.into(),
            files,
        })
    }

    /// The blake3 hash of the bundle's content (not of its name), so the
    /// same scene copied elsewhere is recognised by a worker's cache.
    pub fn content_hash(&self) -> [u8; 32] {
        let mut h = blake3::Hasher::new();
        h.update(&(self.main.len() as u64).to_le_bytes());
        h.update(&self.main);
        for f in &self.files {
            h.update(&(f.uri.len() as u64).to_le_bytes());
            h.update(f.uri.as_bytes());
            h.update(&(f.data.len() as u64).to_le_bytes());
            h.update(&f.data);
        }
        *h.finalize().as_bytes()
    }

    /// The files the bundle was read from, `main` (the path it was given)
    /// first, then each external file's: for a caller that must not
    /// overwrite them.
    pub fn paths(&self, main: &Path) -> Vec<PathBuf> {
        let base = main.parent().map(Path::to_path_buf).unwrap_or_default();
        std::iter::once(main.to_path_buf())
            .chain(
                self.files
                    .iter()
                    .filter_map(|f| resolve_uri(&base, &f.uri).ok()),
            )
            .collect()
    }

    /// The bytes of the external file named `uri`, if the bundle carries it.
    pub fn file(&self, uri: &str) -> Option<&[u8]> {
        self.files
            .iter()
            .find(|f| f.uri == uri)
            .map(|f| f.data.as_ref())
    }
}

/// `Err(why)` for an image the glTF 2.0 schema does not allow and the
/// gltf crate's `image.source()` panics on: neither or both of a URI and a
/// bufferView, a bufferView without a mimeType, or one that does not exist.
fn check_images(json: &gltf::json::Root) -> Result<(), String> {
    for (i, image) in json.images.iter().enumerate() {
        match (&image.uri, &image.buffer_view, &image.mime_type) {
            (Some(_), None, _) => {}
            (None, Some(view), Some(_)) if view.value() < json.buffer_views.len() => {}
            (None, Some(view), Some(_)) => {
                return Err(format!(
                    "images[{i}]: bufferView {} does not exist ({} bufferViews)",
                    view.value(),
                    json.buffer_views.len()
                ));
            }
            (None, Some(_), None) => {
                return Err(format!(
                    "images[{i}]: an image in a bufferView needs a mimeType"
                ));
            }
            (None, None, _) => {
                return Err(format!("images[{i}]: has neither a uri nor a bufferView"));
            }
            (Some(_), Some(_), _) => {
                return Err(format!("images[{i}]: has both a uri and a bufferView"));
            }
        }
    }
    Ok(())
}

/// A relative URI (percent-encoded, `/`-separated) resolved against the
/// folder of the glTF file, or why it is refused: a scheme other than
/// `data:` (glTF allows none for files), an absolute path, or a part that
/// climbs (`..`) or is not a plain name.
fn resolve_uri(base: &Path, uri: &str) -> Result<PathBuf, String> {
    if let Some((scheme, _)) = uri.split_once(':')
        && !scheme.is_empty()
        && scheme
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c))
    {
        return Err(format!(
            "has the scheme {scheme:?}: only files beside the scene and data: URIs are read"
        ));
    }
    let decoded = percent_decode(uri);
    if decoded.starts_with('/') || decoded.contains('\\') || decoded.contains('\0') {
        return Err("is not a relative path in the scene's folder".into());
    }
    let mut p = base.to_path_buf();
    for part in decoded.split('/') {
        match part {
            "" | "." => continue,
            ".." => return Err("climbs out of the scene's folder (\"..\")".into()),
            _ => p.push(part),
        }
    }
    Ok(p)
}

/// `Ok(Err(why))` unless `file`, with its symbolic links followed, is a
/// regular file inside the canonical folder `root`.
fn inside(root: &Path, file: &Path) -> std::io::Result<Result<(), String>> {
    let real = file.canonicalize()?;
    if !real.starts_with(root) {
        return Ok(Err(format!(
            "leads out of the scene's folder (to {})",
            real.display()
        )));
    }
    if !std::fs::metadata(&real)?.is_file() {
        return Ok(Err(
            "is not a regular file (a device, a FIFO or a folder)".into()
        ));
    }
    Ok(Ok(()))
}

/// The bytes of the regular file `path`, if they fit in `budget` (then
/// taken from it); `None` if they do not. Read through a bound, so a file
/// that grows while read cannot exceed it either.
fn read_bounded(path: &Path, budget: &mut u64) -> std::io::Result<Option<Vec<u8>>> {
    // Asked before the open: opening a FIFO waits for a writer.
    if !std::fs::metadata(path)?.is_file() {
        return Err(std::io::Error::other(
            "not a regular file (a device, a FIFO or a folder)",
        ));
    }
    let f = std::fs::File::open(path)?;
    let meta = f.metadata()?;
    if meta.len() > *budget {
        return Ok(None);
    }
    let mut data = Vec::with_capacity(meta.len() as usize);
    f.take(*budget + 1).read_to_end(&mut data)?;
    if data.len() as u64 > *budget {
        return Ok(None);
    }
    *budget -= data.len() as u64;
    Ok(Some(data))
}

fn percent_decode(s: &str) -> String {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            let hex = std::str::from_utf8(&bytes[i + 1..i + 3]).ok();
            if let Some(v) = hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                out.push(v);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percent_decoding() {
        assert_eq!(percent_decode("a%20b.bin"), "a b.bin");
        assert_eq!(percent_decode("plain.bin"), "plain.bin");
        assert_eq!(percent_decode("bad%2"), "bad%2");
        assert_eq!(percent_decode("end%41"), "endA");
    }

    #[test]
    fn cornell_box_bundle_carries_its_buffer() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/cornell-box/scene.gltf");
        let b = SceneBundle::from_path(&path).unwrap();
        assert_eq!(b.files.len(), 1);
        assert_eq!(b.files[0].uri, "scene.bin");
        assert_eq!(b.files[0].data.len(), 23712);
        assert_eq!(b.content_hash(), b.clone().content_hash());
    }

    #[test]
    fn missing_file_is_named() {
        let err = SceneBundle::from_path(Path::new("/nonexistent/x.gltf")).unwrap_err();
        assert!(
            err.to_string()
                .starts_with("/nonexistent/x.gltf: cannot read")
        );
    }
}
