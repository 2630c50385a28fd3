//! `sppm compare IMAGE REFERENCE`: RMSE, relative RMSE, 8x8-block RMSE and
//! channel means of an image against a reference.

use super::{exit_code, say};
use crate::compare::{compare_masked, mask_above, read_exr};
use std::path::Path;

pub fn run(image: &Path, reference: &Path, exclude_above: Option<f64>) -> i32 {
    let r = (|| {
        let (a, b) = (read_exr(image)?, read_exr(reference)?);
        let keep = match exclude_above {
            Some(v) => mask_above(&b, v),
            None => vec![true; b.width as usize * b.height as usize],
        };
        let c = compare_masked(&a, &b, &keep)?;
        say(format_args!(
            "rmse {:.6} relative {:.5} block8 {:.6} relative {:.5} means {:.6} {:.6} {:.6} reference {:.6} {:.6} {:.6}",
            c.rmse,
            c.relative_rmse,
            c.block_rmse,
            c.relative_block_rmse,
            c.means[0],
            c.means[1],
            c.means[2],
            c.reference_means[0],
            c.reference_means[1],
            c.reference_means[2]
        ));
        Ok::<_, crate::compare::CompareError>(())
    })();
    exit_code(r)
}
