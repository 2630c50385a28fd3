//! `sppm compare IMAGE REFERENCE`: RMSE, relative RMSE, 8x8-block RMSE and
//! channel means of an image against a reference.

use super::{exit_code, say};
use crate::compare::{compare_masked, mask_above, read_exr, worst_pixels};
use std::path::Path;

pub fn run(image: &Path, reference: &Path, exclude_above: Option<f64>, worst: usize) -> i32 {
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
        if worst > 0 {
            let (w, total) = worst_pixels(&a, &b, &keep, worst);
            let kept = keep.iter().filter(|k| **k).count().max(1) as f64;
            let mean = c.reference_means.iter().sum::<f64>() / 3.0;
            let mut held = 0.0;
            for (k, &(i, e)) in w.iter().enumerate() {
                held += e;
                let (x, y) = (i % b.width as usize, i / b.width as usize);
                let (p, q) = (&a.rgb[i * 3..i * 3 + 3], &b.rgb[i * 3..i * 3 + 3]);
                say(format_args!(
                    "worst {:>5}: ({x}, {y}) image {:.4} {:.4} {:.4} reference {:.4} {:.4} {:.4}; the {} worst hold {:.3} of the squared error, relative rmse without them {:.5}",
                    k + 1,
                    p[0],
                    p[1],
                    p[2],
                    q[0],
                    q[1],
                    q[2],
                    k + 1,
                    held / total.max(f64::MIN_POSITIVE),
                    ((total - held).max(0.0) / (3.0 * kept)).sqrt() / mean
                ));
            }
        }
        Ok::<_, crate::compare::CompareError>(())
    })();
    exit_code(r)
}
