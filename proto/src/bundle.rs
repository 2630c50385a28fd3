//! A scene on the wire: the glTF file plus every external buffer and image it
//! names, so that a worker on another machine needs no files of its own.

use std::path::{Path, PathBuf};

use crate::pb::{SceneBundle, SceneFile};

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
}

impl SceneBundle {
    /// Reads the glTF (or GLB) at `path` and every external file it refers to.
    pub fn from_path(path: &Path) -> Result<Self, BundleError> {
        let name = path.display().to_string();
        let main = std::fs::read(path).map_err(|source| BundleError::Read {
            path: name.clone(),
            source,
        })?;
        let gltf =
            gltf::Gltf::from_slice_without_validation(&main).map_err(|e| BundleError::Parse {
                path: name.clone(),
                message: e.to_string(),
            })?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let mut uris: Vec<(&'static str, String)> = Vec::new();
        for buffer in gltf.buffers() {
            if let gltf::buffer::Source::Uri(uri) = buffer.source() {
                uris.push(("buffer", uri.to_string()));
            }
        }
        for image in gltf.images() {
            if let gltf::image::Source::Uri { uri, .. } = image.source() {
                uris.push(("image", uri.to_string()));
            }
        }
        let mut files: Vec<SceneFile> = Vec::new();
        for (what, uri) in uris {
            if uri.starts_with("data:") || files.iter().any(|f| f.uri == uri) {
                continue;
            }
            let file = resolve_uri(&base, &uri);
            let data = std::fs::read(&file).map_err(|source| BundleError::Reference {
                path: name.clone(),
                what,
                uri: uri.clone(),
                file: file.display().to_string(),
                source,
            })?;
            files.push(SceneFile {
                uri,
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

    /// The bytes of the external file named `uri`, if the bundle carries it.
    pub fn file(&self, uri: &str) -> Option<&[u8]> {
        self.files
            .iter()
            .find(|f| f.uri == uri)
            .map(|f| f.data.as_ref())
    }
}

/// A relative URI (percent-encoded, `/`-separated) resolved against the
/// folder of the glTF file.
fn resolve_uri(base: &Path, uri: &str) -> PathBuf {
    let decoded = percent_decode(uri);
    let mut p = base.to_path_buf();
    for part in decoded.split('/') {
        p.push(part);
    }
    p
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
