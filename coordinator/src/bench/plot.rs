//! The accuracy figure: relative RMSE against wall time, log-log, one line
//! per integrator, its fitted slope in the legend.

use super::table::Row;
use plotters::prelude::*;
use std::path::Path;

/// DejaVu Sans (free licence, `assets/DejaVuSans-LICENSE.txt`): plotters'
/// ab_glyph text needs a registered font, and none is assumed installed.
static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// A log axis's tick: two significant digits, no float noise (0.7, 0.05, 20).
fn tick(v: f64) -> String {
    if v <= 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (1 - v.log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

/// Why a plot could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("{path}: cannot draw: {message}")]
pub struct PlotError {
    pub path: String,
    pub message: String,
}

/// Draws `lines` (a name with its rows and fitted slope) to `path` as PNG.
pub fn accuracy(
    path: &Path,
    title: &str,
    y_label: &str,
    lines: &[(String, Vec<Row>, Option<f64>)],
) -> Result<(), PlotError> {
    let err = |e: &dyn std::fmt::Display| PlotError {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
        .map_err(|_| err(&"the bundled font is not a valid TTF"))?;
    let pts: Vec<(f64, f64)> = lines
        .iter()
        .flat_map(|(_, rows, _)| rows.iter().map(|r| (r.seconds, r.error())))
        .filter(|(t, e)| *t > 0.0 && *e > 0.0)
        .collect();
    if pts.is_empty() {
        // Every error 0 (an exact render, such as a furnace against its
        // analytic answer): a log scale has nothing to show, and the run
        // is not a failure, so the picture says so.
        let root = BitMapBackend::new(path, (960, 640)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let root = root
            .titled(title, ("sans-serif", 22))
            .map_err(|e| err(&e))?;
        root.draw(&Text::new(
            "every error is 0: nothing to draw on a log scale",
            (240, 280),
            ("sans-serif", 20),
        ))
        .map_err(|e| err(&e))?;
        return root.present().map_err(|e| err(&e));
    }
    let (t0, t1) = pts
        .iter()
        .fold((f64::MAX, 0f64), |a, p| (a.0.min(p.0), a.1.max(p.0)));
    let (e0, e1) = pts
        .iter()
        .fold((f64::MAX, 0f64), |a, p| (a.0.min(p.1), a.1.max(p.1)));
    let root = BitMapBackend::new(path, (960, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(
            (t0 / 1.5..t1 * 1.5).log_scale(),
            (e0 / 1.5..e1 * 1.5).log_scale(),
        )
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .x_desc("wall time (s)")
        .y_desc(y_label)
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| err(&e))?;
    for (k, (name, rows, slope)) in lines.iter().enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        let series: Vec<(f64, f64)> = rows
            .iter()
            .map(|r| (r.seconds, r.error()))
            .filter(|(t, e)| *t > 0.0 && *e > 0.0)
            .collect();
        let label = match slope {
            Some(s) => format!("{name} (slope {s:.2})"),
            None => name.clone(),
        };
        chart
            .draw_series(LineSeries::new(series.clone(), colour.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label(label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        chart
            .draw_series(series.iter().map(|&p| Circle::new(p, 3, colour.filled())))
            .map_err(|e| err(&e))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

/// Draws the time-to-error speed-up against workers to `path`: each
/// round's speed-up a point, their mean a line, and the ideal (n) dashed.
pub fn speedup(path: &Path, title: &str, counts: &[(u32, Vec<f64>)]) -> Result<(), PlotError> {
    let err = |e: &dyn std::fmt::Display| PlotError {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
        .map_err(|_| err(&"the bundled font is not a valid TTF"))?;
    let most = counts.iter().map(|c| c.0).max().unwrap_or(1).max(2) as f64;
    let top = counts
        .iter()
        .flat_map(|c| c.1.iter().copied())
        .fold(most, f64::max);
    let root = BitMapBackend::new(path, (800, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(0.5..most + 0.5, 0.0..top * 1.1)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("workers")
        .y_desc("time-to-error speed-up")
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| err(&e))?;
    chart
        .draw_series(DashedLineSeries::new(
            vec![(1.0, 1.0), (most, most)],
            8,
            6,
            BLACK.stroke_width(1),
        ))
        .map_err(|e| err(&e))?
        .label("ideal")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    let colour = COLOURS[0];
    let mean: Vec<(f64, f64)> = counts
        .iter()
        .filter(|c| !c.1.is_empty())
        .map(|c| (c.0 as f64, c.1.iter().sum::<f64>() / c.1.len() as f64))
        .collect();
    chart
        .draw_series(LineSeries::new(mean, colour.stroke_width(2)))
        .map_err(|e| err(&e))?
        .label("measured (mean of rounds; points: rounds)")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
    chart
        .draw_series(counts.iter().flat_map(|c| {
            c.1.iter()
                .map(move |&s| Circle::new((c.0 as f64, s), 4, colour.filled()))
        }))
        .map_err(|e| err(&e))?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

#[cfg(test)]
mod tests {
    #[test]
    fn ticks_have_two_significant_digits() {
        assert_eq!(super::tick(0.7000000001), "0.70");
        assert_eq!(super::tick(0.05), "0.050");
        assert_eq!(super::tick(20.0), "20");
        assert_eq!(super::tick(3.0), "3.0");
    }
}
