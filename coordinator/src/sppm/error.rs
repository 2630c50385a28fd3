//! Progressive error estimation after Hachisuka, Jarosz & Jensen (2010):
//! per region a bias estimate and a noise estimate, and from them a bound
//! |bias| + t sqrt(variance / iterations) at a confidence, t with the
//! noise estimate's own degrees of freedom (`ErrorStats::noise_dof`). The formulas,
//! and where they come from, are in `docs/error-estimation.md`.
//!
//! Both come from one fact of the radius reduction: with
//! tau' = (tau + Phi) R2' / R2, tau_i / R2_(i+1) = sum_j Phi_j / R2_j, so
//! the SPPM estimate after i iterations is exactly the photon-weighted mean
//! of the iterations' own estimates l_j = Ld_j + Phi_j / (pi R2_j N_j).
//! Its noise is the spread of the l_j over sqrt(i); its bias is the mean of
//! the iterations' kernel biases, each estimated from the same photons by
//! the kernel's Laplacian (the workers' bias-weighted flux).
//!
//! Step 5 of an SPPM/PPM iteration: the error estimate (docs/design.md, "The iteration, step by step").

use crate::output::Image;
use rayon::prelude::*;

/// One region's sums over iterations, in f64.
#[derive(Clone, Copy, Debug, Default, PartialEq, bincode::Encode, bincode::Decode)]
pub struct ErrorStats {
    /// Sum over iterations of l_j (RGB).
    pub sum: [f64; 3],
    /// Sum over iterations of l_j^2.
    pub sum_sq: [f64; 3],
    /// Sum over iterations of the iteration's bias estimate
    /// b_j = beta_j / (pi R2_j N_j).
    pub bias: [f64; 3],
    /// Sum over iterations of b_j^2.
    pub bias_sq: [f64; 3],
    /// The last iteration's l_j and b_j, and the sums of the squared
    /// differences of successive ones (for the variance, see `estimates`).
    pub last: [f64; 3],
    pub last_bias: [f64; 3],
    pub sum_d2: [f64; 3],
    pub bias_d2: [f64; 3],
    /// The sum of the fourth powers of the successive differences of the
    /// l_j: with `sum_d2`, the tails of the iterations' estimates (see
    /// `noise_dof`).
    pub sum_d4: [f64; 3],
    /// Iterations added.
    pub n: u64,
}

impl ErrorStats {
    /// Adds iteration j: direct light `ld`, kernel-weighted flux `phi` and
    /// bias-weighted flux `beta` at disk area `area` (pi R2_j), from
    /// `photons` emitted.
    pub fn add_iteration(
        &mut self,
        ld: [f64; 3],
        phi: [f64; 3],
        beta: [f64; 3],
        area: f64,
        photons: u64,
    ) {
        let denom = area * photons as f64;
        for c in 0..3 {
            let (l, b) = if denom > 0.0 {
                (ld[c] + phi[c] / denom, beta[c] / denom)
            } else {
                (ld[c], 0.0)
            };
            self.sum[c] += l;
            self.sum_sq[c] += l * l;
            self.bias[c] += b;
            self.bias_sq[c] += b * b;
            if self.n > 0 {
                let d2 = (l - self.last[c]).powi(2);
                self.sum_d2[c] += d2;
                self.sum_d4[c] += d2 * d2;
                self.bias_d2[c] += (b - self.last_bias[c]).powi(2);
            }
            self.last[c] = l;
            self.last_bias[c] = b;
        }
        self.n += 1;
    }

    /// Per channel: the bias estimate (mean of the b_j), its standard
    /// error, and the standard error of the radiance estimate (the mean of
    /// the l_j); the standard errors are infinite below 2 iterations.
    ///
    /// The variances come from successive differences (von Neumann's mean
    /// square successive difference, sum (x_j - x_(j-1))^2 / (2 (n - 1))):
    /// as the radius shrinks, the iterations' estimates drift (their kernel
    /// bias shrinks with R^2), and the plain sample variance would count the
    /// drift as noise.
    pub fn estimates(&self) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let (mut bias, mut bias_se, mut se) = ([0.0; 3], [f64::INFINITY; 3], [f64::INFINITY; 3]);
        let n = self.n as f64;
        let spread = |d2: f64| (d2 / (2.0 * (n - 1.0)) / n).sqrt();
        for c in 0..3 {
            if self.n > 0 {
                bias[c] = self.bias[c] / n;
            }
            if self.n >= 2 {
                se[c] = spread(self.sum_d2[c]);
                bias_se[c] = spread(self.bias_d2[c]);
            }
        }
        (bias, bias_se, se)
    }

    /// Per channel, the degrees of freedom of the noise estimate: how
    /// many a Student t quantile may assume for it (at least 1, infinite
    /// below 2 iterations, where the noise itself is infinite).
    ///
    /// The von Neumann estimate delta^2 = sum d_j^2 / (2 (n - 1)) of the
    /// variance of independent x_j (d_j = x_j - x_(j-1)) has, for n large,
    /// Var(delta^2) = sigma^4 [(n - 1)(2 k + 2) + 2 (n - 2)(k - 1)] /
    /// (4 (n - 1)^2), where k = mu_4 / sigma^4 is the x_j's kurtosis (the
    /// d_j^2 are 1-dependent: Var(d^2) = (2 k + 2) sigma^4 and
    /// Cov(d_j^2, d_(j+1)^2) = (k - 1) sigma^4). A chi-square of nu degrees
    /// has variance 2 sigma^4 / nu, so Satterthwaite's nu is 2 sigma^4 /
    /// Var(delta^2): 2 (n - 1) / 3 for Gaussian x_j, and few where rare
    /// iterations carry most of a pixel's light (a glossy highlight, a
    /// caustic's photons), whose noise estimate is itself mostly luck.
    /// The kurtosis comes from the same differences: E d^4 = 2 mu_4 + 6
    /// sigma^4 and E d^2 = 2 sigma^2, so k = 2 E d^4 / (E d^2)^2 - 3.
    pub fn noise_dof(&self) -> [f64; 3] {
        if self.n < 2 {
            return [f64::INFINITY; 3];
        }
        let m = (self.n - 1) as f64;
        std::array::from_fn(|c| {
            let (m2, m4) = (self.sum_d2[c] / m, self.sum_d4[c] / m);
            if m2 <= 0.0 || !m4.is_finite() {
                // No spread at all: no noise, the quantile does not matter.
                return m;
            }
            // A kurtosis is at least 1; the estimate may fall below.
            let k = (2.0 * m4 / (m2 * m2) - 3.0).max(1.0);
            let var = (m * (2.0 * k + 2.0) + 2.0 * (m - 1.0) * (k - 1.0)) / (4.0 * m * m);
            (2.0 / var).clamp(1.0, m)
        })
    }
}

/// Two-sided t quantiles at one confidence for 1, 2, ... `max` degrees of
/// freedom, looked up for a noise estimate's Satterthwaite degrees: a
/// pixel's channel rounds its degrees down (fewer is the wider quantile).
pub struct Quantiles {
    table: Vec<f64>,
}

impl Quantiles {
    pub fn new(confidence: f64, max: u64) -> Quantiles {
        let max = max.clamp(1, MAX_DOF);
        Quantiles {
            table: (1..=max).map(|d| t_quantile(confidence, d)).collect(),
        }
    }

    /// The quantile for `dof` degrees of freedom (at least 1; beyond the
    /// table, its last).
    pub fn at(&self, dof: f64) -> f64 {
        let i = (dof.floor().max(1.0) as usize).min(self.table.len()) - 1;
        self.table[i]
    }
}

/// The most degrees of freedom the table holds: beyond, the t quantile
/// differs from the normal's by under 0.03% (1.6452 against 1.6449 at
/// 0.9), and the table would cost a quantile per iteration.
const MAX_DOF: u64 = 4096;

/// The two-sided Student t quantile for `confidence` with `dof` degrees
/// of freedom: P(|T| <= t) = confidence.
pub fn t_quantile(confidence: f64, dof: u64) -> f64 {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    let p = 0.5 + confidence / 2.0;
    match StudentsT::new(0.0, 1.0, dof.max(1) as f64) {
        Ok(t) => t.inverse_cdf(p),
        Err(_) => f64::INFINITY,
    }
}

/// The least number of its standard errors by which the bias estimate is
/// shrunk: only a bias that a two-sided 95% test tells from zero counts.
pub const BIAS_Z: f64 = 1.96;

/// The per-pixel error images of a render.
pub struct ErrorImages {
    /// max(0, |bias| - t se_bias) + t_nu se, RGB, in the image's units.
    pub bound: Image,
    /// The bias estimate (signed), before shrinking.
    pub bias: Image,
    /// t_nu se: the noise part of the bound, t_nu with the channel's
    /// `noise_dof`.
    pub noise: Image,
    /// se: the standard error of the estimate, the noise before any
    /// quantile (for a bound at another confidence, or a denoiser).
    pub se: Image,
    /// |bias| / (t_nu se), RGB (0 where there is no noise estimate yet).
    pub ratio: Image,
}

/// Error images at `confidence` for statistics `err` after `iterations`.
///
/// The bias enters the bound shrunk by its own noise, max(0, |b| - t
/// se_b): the Laplacian estimate is noisy, and the magnitude of a noisy
/// estimate of a small bias is biased upwards (on cornell-box the raw |b|
/// made the bound cover 96% of pixels at confidence 0.9 and 73% at 0.5).
pub fn images(
    width: u32,
    height: u32,
    err: &[ErrorStats],
    iterations: u64,
    confidence: f64,
) -> ErrorImages {
    let t = if iterations >= 2 {
        t_quantile(confidence, iterations - 1)
    } else {
        f64::INFINITY
    };
    let quantiles = Quantiles::new(confidence, iterations.saturating_sub(1));
    let mut out = ErrorImages {
        bound: Image::new(width, height),
        bias: Image::new(width, height),
        noise: Image::new(width, height),
        se: Image::new(width, height),
        ratio: Image::new(width, height),
    };
    // Every pixel on its own, so on the rayon pool: with `--target-error`
    // this runs after every merge, while the workers wait.
    out.bound
        .rgb
        .par_chunks_mut(3)
        .zip(out.bias.rgb.par_chunks_mut(3))
        .zip(out.noise.rgb.par_chunks_mut(3))
        .zip(out.se.rgb.par_chunks_mut(3))
        .zip(out.ratio.rgb.par_chunks_mut(3))
        .zip(err)
        .for_each(|(((((bound, bias_out), noise_out), se_out), ratio), e)| {
            let (bias, bias_se, se) = e.estimates();
            let dof = e.noise_dof();
            for c in 0..3 {
                let noise = if se[c].is_finite() {
                    quantiles.at(dof[c]) * se[c]
                } else {
                    f64::INFINITY
                };
                let b = (bias[c].abs() - t.max(BIAS_Z) * bias_se[c]).max(0.0);
                bound[c] = (b + noise) as f32;
                bias_out[c] = bias[c] as f32;
                noise_out[c] = noise as f32;
                se_out[c] = se[c] as f32;
                ratio[c] = if noise > 0.0 && noise.is_finite() {
                    (b / noise) as f32
                } else {
                    0.0
                };
            }
        });
    out
}

impl ErrorImages {
    /// The error images of pixels of `s` x `s` regions (PPM's strata): the
    /// mean bound, bias and noise (the mean of bounds bounds the mean's
    /// error), the mean standard error, and the ratio of the mean shrunk bias to the mean noise.
    pub fn mean_of_blocks(self, s: u32) -> ErrorImages {
        if s <= 1 {
            return self;
        }
        let (bound, noise) = (self.bound.mean_of_blocks(s), self.noise.mean_of_blocks(s));
        let mut ratio = noise.clone();
        for (r, (&b, &n)) in ratio.rgb.iter_mut().zip(bound.rgb.iter().zip(&noise.rgb)) {
            *r = if n > 0.0 && n.is_finite() {
                (b - n).max(0.0) / n
            } else {
                0.0
            };
        }
        ErrorImages {
            bound,
            bias: self.bias.mean_of_blocks(s),
            noise,
            se: self.se.mean_of_blocks(s),
            ratio,
        }
    }
}

/// The error images of `r`'s pixels at `confidence`.
pub fn of_regions(r: &super::Regions, confidence: f64) -> ErrorImages {
    images(r.width, r.height, &r.err, r.iterations, confidence).mean_of_blocks(r.strata)
}

/// A pixel's relative bound: its largest channel bound over its largest
/// channel radiance, floored at `lo` (so a dim channel of a coloured pixel
/// is held to the pixel's brightness, not its own).
#[inline]
fn relative(img: &Image, bound: &Image, i: usize, lo: f64) -> f64 {
    let l = (0..3)
        .map(|c| img.rgb[i * 3 + c] as f64)
        .fold(0.0, f64::max);
    let b = (0..3)
        .map(|c| bound.rgb[i * 3 + c] as f64)
        .fold(0.0, f64::max);
    b / l.max(lo)
}

/// The image's mean radiance times `floor`: the smallest radiance a
/// relative error is taken against.
fn floor_of(img: &Image, floor: f64) -> f64 {
    let mean = img.rgb.iter().map(|&v| v as f64).sum::<f64>() / img.rgb.len().max(1) as f64;
    (floor * mean).max(f64::MIN_POSITIVE)
}

/// The share of pixels whose relative bound (see `relative`) is under
/// `target`, and the median relative bound.
pub fn coverage(img: &Image, bound: &Image, target: f64, floor: f64) -> (f64, f64) {
    let n = img.rgb.len() / 3;
    if n == 0 {
        return (0.0, f64::INFINITY);
    }
    let lo = floor_of(img, floor);
    let mut rel: Vec<f64> = (0..n)
        .into_par_iter()
        .map(|i| relative(img, bound, i, lo))
        .collect();
    let under = rel.iter().filter(|&&r| r <= target).count();
    // The element a sort would put at n / 2, without the sort.
    let (_, median, _) = rel.select_nth_unstable_by(n / 2, f64::total_cmp);
    (under as f64 / n as f64, *median)
}

/// A colour ramp: dark blue (0) through cyan, green and yellow to red (1).
fn ramp(x: f64) -> [f32; 3] {
    let x = x.clamp(0.0, 1.0) as f32;
    let stops = [
        [0.0, 0.0, 0.4],
        [0.0, 0.6, 1.0],
        [0.0, 0.8, 0.2],
        [1.0, 0.9, 0.0],
        [0.9, 0.0, 0.0],
    ];
    let f = x * 4.0;
    let i = (f as usize).min(3);
    let t = f - i as f32;
    [0, 1, 2].map(|c| stops[i][c] * (1.0 - t) + stops[i + 1][c] * t)
}

/// The relative bound of each pixel (see `relative`) in false colour, log
/// scale: blue 0.1%, green about 1%, yellow about 10%, red 100% and more.
pub fn false_colour_error(img: &Image, bound: &Image, floor: f64) -> Image {
    let lo = floor_of(img, floor);
    let mut out = Image::new(img.width, img.height);
    out.rgb.par_chunks_mut(3).enumerate().for_each(|(i, px)| {
        let x = (relative(img, bound, i, lo).max(1e-3).log10() + 3.0) / 3.0;
        px.copy_from_slice(&ramp(x));
    });
    out
}

/// |bias| / noise in false colour, as the paper shows it: green where
/// noise dominates, red where bias does (worst channel; r / (1 + r)).
pub fn false_colour_ratio(ratio: &Image) -> Image {
    let mut out = Image::new(ratio.width, ratio.height);
    out.rgb
        .par_chunks_mut(3)
        .zip(ratio.rgb.par_chunks(3))
        .for_each(|(px, q)| {
            let r = q.iter().map(|&v| v as f64).fold(0.0, f64::max);
            let x = (r / (1.0 + r)) as f32;
            px.copy_from_slice(&[x, 1.0 - x, 0.0]);
        });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_quantiles_are_the_tables() {
        // Two-sided 90%: t(0.95, 1) = 6.314, t(0.95, 10) = 1.812, normal 1.645.
        assert!((t_quantile(0.9, 1) - 6.3138).abs() < 1e-3);
        assert!((t_quantile(0.9, 10) - 1.8125).abs() < 1e-3);
        assert!((t_quantile(0.9, 100_000) - 1.6449).abs() < 1e-3);
        assert!((t_quantile(0.5, 100_000) - 0.6745).abs() < 1e-3);
    }

    /// Iterations with known estimates: the mean, the standard error of
    /// the mean and the photon-weighted bias come out as computed by hand.
    #[test]
    fn stats_give_the_mean_spread_and_bias() {
        let mut e = ErrorStats::default();
        // l_j = Ld + phi / (area photons) = 1 + phi / 10.
        for phi in [0.0, 10.0, 20.0, 30.0] {
            e.add_iteration([1.0; 3], [phi; 3], [2.0, -2.0, 0.0], 5.0, 2);
        }
        assert_eq!(e.n, 4);
        assert_eq!(e.sum[0], 4.0 + 6.0);
        let (bias, bias_se, se) = e.estimates();
        // Successive differences of {1, 2, 3, 4}: 3 x 1^2 / (2 x 3) = 1/2
        // (a steady drift, not noise: the sample variance would say 5/3).
        assert!((se[0] - (0.5f64 / 4.0).sqrt()).abs() < 1e-12);
        // b_j = 2 / (5 x 2) every iteration: no spread.
        assert!((bias[0] - 0.2).abs() < 1e-12 && (bias[1] + 0.2).abs() < 1e-12);
        assert!(bias_se[0] < 1e-12);
        let one = {
            let mut o = ErrorStats::default();
            o.add_iteration([1.0; 3], [0.0; 3], [0.0; 3], 1.0, 1);
            o
        };
        assert!(one.estimates().2[0].is_infinite());
    }

    /// The noise estimate's degrees of freedom, worked by hand for 64
    /// iterations (m = 63 differences).
    #[test]
    fn noise_dof_follows_the_kurtosis() {
        // Gaussian differences (E d^2 = 2, E d^4 = 12: k = 3):
        // Var = (63 x 8 + 2 x 62 x 2) / (4 x 63^2) = 752 / 15,876, nu = 42.22,
        // about 2 (n - 1) / 3.
        let gaussian = ErrorStats {
            n: 64,
            sum_d2: [2.0 * 63.0; 3],
            sum_d4: [12.0 * 63.0; 3],
            ..Default::default()
        };
        assert!((gaussian.noise_dof()[0] - 2.0 * 15_876.0 / 752.0).abs() < 1e-9);
        // One lucky iteration of h among 63 of 0: two differences of +-h,
        // k = 2 (2 / 63) / (2 / 63)^2 - 3 = 60, Var = (63 x 122 + 2 x 62 x 59)
        // / 15,876, nu = 2.1165.
        let mut lucky = ErrorStats::default();
        for j in 0..64 {
            let phi = if j == 20 { 50.0 } else { 0.0 };
            lucky.add_iteration([0.0; 3], [phi; 3], [0.0; 3], 1.0, 1);
        }
        let nu = lucky.noise_dof()[0];
        assert!((nu - 2.0 * 15_876.0 / 15_002.0).abs() < 1e-9, "{nu}");
        // Alternating +-1 (every difference 2: k estimated at -1, held at
        // 1): nu = 2 x 63 = 126, held at the 63 differences.
        let mut steady = ErrorStats::default();
        for j in 0..64 {
            steady.add_iteration([(j % 2) as f64; 3], [0.0; 3], [0.0; 3], 1.0, 1);
        }
        assert_eq!(steady.noise_dof()[0], 63.0);
        // No spread: the differences' count; one iteration: infinite.
        assert_eq!(
            ErrorStats {
                n: 10,
                ..Default::default()
            }
            .noise_dof()[0],
            9.0
        );
        assert!(
            ErrorStats {
                n: 1,
                ..Default::default()
            }
            .noise_dof()[0]
                .is_infinite()
        );
        // The lucky pixel's quantile at 0.9: t(0.95, 2) = 2.920.
        let q = Quantiles::new(0.9, 63);
        assert!((q.at(nu) - 2.9200).abs() < 1e-3);
        assert!((q.at(1e9) - t_quantile(0.9, 63)).abs() < 1e-12);
    }

    #[test]
    fn coverage_counts_pixels_under_the_target() {
        let mut img = Image::new(2, 1);
        img.rgb = vec![1.0, 1.0, 1.0, 0.0, 0.0, 0.0];
        let mut bound = Image::new(2, 1);
        bound.rgb = vec![0.04, 0.049, 0.01, 0.001, 0.001, 0.001];
        // Pixel 0: largest channel bound 0.049 of radiance 1: 4.9% <= 5%.
        // Pixel 1: black, floored at 1% of the mean 0.5 = 0.005:
        // 0.001 / 0.005 = 20% > 5%.
        assert_eq!(coverage(&img, &bound, 0.05, 0.01).0, 0.5);
        assert_eq!(coverage(&img, &bound, 0.25, 0.01).0, 1.0);
    }
}
