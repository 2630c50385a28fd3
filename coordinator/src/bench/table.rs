//! The accuracy benchmark's rows: written as `accuracy.csv`, and read
//! back (ours or another renderer's) for the plot.

use std::path::Path;

/// One checkpoint of one integrator.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub integrator: String,
    /// Wall seconds since the workers had the scene.
    pub seconds: f64,
    /// Photons (sppm, ppm) or camera samples (pt, pm).
    pub samples: u64,
    /// Iterations (sppm, ppm) or passes (pt, pm).
    pub iterations: u64,
    pub rmse: f64,
    pub relative_rmse: f64,
    pub block_rmse: f64,
    pub relative_block_rmse: f64,
    /// The relative RMSE with the reference's own noise taken out in
    /// quadrature (when the reference's variance is known).
    pub relative_rmse_net: Option<f64>,
}

impl Row {
    /// The error the plot and the fit use: net of the reference's noise when known.
    pub fn error(&self) -> f64 {
        self.relative_rmse_net.unwrap_or(self.relative_rmse)
    }
}

/// The columns of a row, in CSV and console order.
pub const COLUMNS: [&str; 9] = [
    "integrator",
    "seconds",
    "samples",
    "iterations",
    "rmse",
    "relative_rmse",
    "block_rmse",
    "relative_block_rmse",
    "relative_rmse_net",
];

/// Where a row is written: a CSV file (full precision, empty for a missing
/// value) or the console (a few digits, `-`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    Csv,
    Console,
}

impl Row {
    /// The row's values as text, one per column of [`COLUMNS`].
    pub fn cells(&self, style: Style) -> [String; 9] {
        let csv = style == Style::Csv;
        let real = |v: f64| {
            if csv {
                format!("{v:.6e}")
            } else {
                format!("{v:.5}")
            }
        };
        let missing = if csv { "" } else { "-" };
        [
            self.integrator.clone(),
            if csv {
                format!("{:.4}", self.seconds)
            } else {
                format!("{:.3}", self.seconds)
            },
            self.samples.to_string(),
            self.iterations.to_string(),
            real(self.rmse),
            real(self.relative_rmse),
            real(self.block_rmse),
            real(self.relative_block_rmse),
            self.relative_rmse_net.map_or(missing.to_string(), real),
        ]
    }
}

pub fn to_csv(rows: &[Row]) -> String {
    let mut s = COLUMNS.join(",") + "\n";
    for r in rows {
        s += &r.cells(Style::Csv).join(",");
        s.push('\n');
    }
    s
}

/// One console line: the cells right-aligned under [`console_header`].
pub fn console_line(cells: &[String]) -> String {
    let widths = [6, 9, 12, 6, 10, 9, 10, 9, 9];
    cells
        .iter()
        .zip(widths)
        .map(|(c, w)| format!("{c:>w$}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The console table's header.
pub fn console_header() -> String {
    let names = [
        "",
        "seconds",
        "samples",
        "iter",
        "rmse",
        "rel",
        "block",
        "block rel",
        "rel net",
    ];
    console_line(&names.map(String::from))
}

/// A CSV that cannot be read as accuracy rows; the message names the line.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct CsvError(pub String);

impl From<String> for CsvError {
    fn from(s: String) -> Self {
        CsvError(s)
    }
}

impl From<&str> for CsvError {
    fn from(s: &str) -> Self {
        CsvError(s.to_string())
    }
}

/// Why a CSV file was refused.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    #[error(transparent)]
    File(#[from] crate::output::FileError),
    #[error("{path}: {error}")]
    Csv { path: String, error: CsvError },
}

/// Reads rows from a CSV with a header naming at least `integrator`,
/// `seconds` and `relative_rmse`; other known columns are optional.
pub fn read_csv(path: &Path) -> Result<Vec<Row>, TableError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| crate::output::FileError::new(path, "cannot read", e))?;
    parse_csv(&text).map_err(|error| TableError::Csv {
        path: path.display().to_string(),
        error,
    })
}

pub fn parse_csv(text: &str) -> Result<Vec<Row>, CsvError> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().ok_or("empty file: no header")?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let col = |n: &str| names.iter().position(|c| *c == n);
    let need = |n: &str| col(n).ok_or(format!("line 1: no column {n:?}"));
    let (ci, cs, ce) = (
        need("integrator")?,
        need("seconds")?,
        need("relative_rmse")?,
    );
    let mut rows = Vec::new();
    for (i, line) in lines {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let at = |c: Option<usize>| c.and_then(|c| f.get(c)).filter(|v| !v.is_empty());
        let num = |c: Option<usize>, name: &str| -> Result<Option<f64>, String> {
            at(c)
                .map(|v| {
                    v.parse::<f64>()
                        .ok()
                        .filter(|x| x.is_finite() && *x >= 0.0)
                        .ok_or(format!("line {}: {name} {v:?} is not a number >= 0", i + 1))
                })
                .transpose()
        };
        let integrator = at(Some(ci))
            .ok_or(format!("line {}: no integrator", i + 1))?
            .to_string();
        let required =
            |c, name: &str| num(Some(c), name)?.ok_or(format!("line {}: no {name}", i + 1));
        rows.push(Row {
            integrator,
            seconds: required(cs, "seconds")?,
            samples: num(col("samples"), "samples")?.unwrap_or(0.0) as u64,
            iterations: num(col("iterations"), "iterations")?.unwrap_or(0.0) as u64,
            rmse: num(col("rmse"), "rmse")?.unwrap_or(f64::NAN),
            relative_rmse: required(ce, "relative_rmse")?,
            block_rmse: num(col("block_rmse"), "block_rmse")?.unwrap_or(f64::NAN),
            relative_block_rmse: num(col("relative_block_rmse"), "relative_block_rmse")?
                .unwrap_or(f64::NAN),
            relative_rmse_net: num(col("relative_rmse_net"), "relative_rmse_net")?,
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_survive_a_round_trip_and_bad_files_are_named() {
        let rows = vec![
            Row {
                integrator: "sppm".into(),
                seconds: 1.5,
                samples: 65536,
                iterations: 1,
                rmse: 0.25,
                relative_rmse: 1.25,
                block_rmse: 0.125,
                relative_block_rmse: 0.5,
                relative_rmse_net: Some(1.0),
            },
            Row {
                integrator: "pt".into(),
                seconds: 3.0,
                samples: 7,
                iterations: 2,
                rmse: 0.5,
                relative_rmse: 2.5,
                block_rmse: 0.25,
                relative_block_rmse: 1.0,
                relative_rmse_net: None,
            },
        ];
        assert_eq!(parse_csv(&to_csv(&rows)).unwrap(), rows);
        // Another renderer's file needs only three columns, in any order.
        let other = parse_csv("relative_rmse,integrator,seconds\n0.5,mitsuba,2\n").unwrap();
        assert_eq!(
            (
                other[0].integrator.as_str(),
                other[0].seconds,
                other[0].error()
            ),
            ("mitsuba", 2.0, 0.5)
        );
        assert!(
            parse_csv("integrator,seconds\n")
                .unwrap_err()
                .0
                .contains("relative_rmse")
        );
        assert!(
            parse_csv("integrator,seconds,relative_rmse\nx,1,nan\n")
                .unwrap_err()
                .0
                .contains("line 2")
        );
        assert!(parse_csv("").is_err());
    }
}
