//! `sppm average A.exr B.exr ... --out OUT.exr`: the mean of passes (a
//! reference made in parts) and, from two passes on, the variance of that
//! mean beside it (`OUT-stem.variance.exr`).

use super::exit_code;
use crate::compare::{CompareError, average, read_exr, variance_of_mean};
use crate::output::{self, FileError};
use std::path::{Path, PathBuf};

pub fn run(images: &[PathBuf], out: &Path) -> i32 {
    let r = (|| {
        let v = images
            .iter()
            .map(|p| read_exr(p))
            .collect::<Result<Vec<_>, _>>()?;
        if let Some(dir) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| FileError::new(dir, "cannot create", e))?;
        }
        crate::render::write_outputs(out, average(&v)?)?;
        if v.len() >= 2 {
            let variance = out.with_file_name(format!(
                "{}.variance.exr",
                out.file_stem().unwrap_or_default().to_string_lossy()
            ));
            output::write_exr(&variance, &variance_of_mean(&v)?)?;
        }
        Ok::<_, CompareError>(())
    })();
    exit_code(r)
}
