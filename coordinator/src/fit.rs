//! The least-squares fits that the benchmarks and the live page share.

/// The least-squares slope of log y against log x: the convergence rate
/// of an error that falls as x^slope. `None` for fewer than two points or
/// points at one x.
pub fn log_log_slope(points: &[(f64, f64)]) -> Option<f64> {
    let p: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && x.is_finite() && y.is_finite())
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if p.len() < 2 {
        return None;
    }
    let n = p.len() as f64;
    let (mx, my) = (
        p.iter().map(|q| q.0).sum::<f64>() / n,
        p.iter().map(|q| q.1).sum::<f64>() / n,
    );
    let sxx: f64 = p.iter().map(|q| (q.0 - mx).powi(2)).sum();
    let sxy: f64 = p.iter().map(|q| (q.0 - mx) * (q.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_slope_of_a_power_law_is_its_exponent() {
        let pts: Vec<(f64, f64)> = (1..20)
            .map(|i| (i as f64, 3.0 * (i as f64).powf(-0.5)))
            .collect();
        assert!((log_log_slope(&pts).unwrap() + 0.5).abs() < 1e-12);
        let third: Vec<(f64, f64)> = [0.1, 1.0, 10.0, 100.0]
            .iter()
            .map(|&t| (t, 0.2 * f64::powf(t, -1.0 / 3.0)))
            .collect();
        assert!((log_log_slope(&third).unwrap() + 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(log_log_slope(&[(1.0, 1.0)]), None);
        assert_eq!(log_log_slope(&[(2.0, 1.0), (2.0, 3.0)]), None);
        // Zero or negative values cannot be on a log scale: left out.
        assert!(log_log_slope(&[(1.0, 1.0), (2.0, 0.5), (3.0, 0.0)]).unwrap() < 0.0);
    }
}
