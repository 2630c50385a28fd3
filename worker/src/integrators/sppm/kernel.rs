//! The density-estimation kernels of SPPM/PPM, as weights of one photon
//! at distance d from a visible point of radius R (t = d / R).
//!
//! The smooth kernel is the one Hachisuka, Jarosz & Jensen (2010) use for
//! their error estimate: Perlin's smootherstep turned down,
//! s(t) = 1 - 10 t^3 + 15 t^4 - 6 t^5, normalised over the disk of radius
//! R, K_R(d) = 7 / (2 pi R^2) s(d / R) (since the integral of s(t) t over
//! [0, 1] is 1/7). A photon's flux weight is pi R^2 K_R = 7/2 s(t), whose
//! mean over the disk is 1, so the accumulated flux tau keeps the meaning
//! (and the radius reduction) of the disk kernel.
//!
//! Bias of the estimate: for a smooth radiance L, E[L^] - L ~ (1/2) mu_2
//! R^2 lap L, with mu_2 R^2 = integral of K_R(y) y_1^2 over the disk
//! = 5/48 R^2 for this kernel; so bias ~ 5/96 R^2 lap L. The Laplacian is
//! estimated from the same photons with the kernel's Laplacian,
//! lap K_R(d) = 7 / (2 pi R^4) (-90 t + 240 t^2 - 150 t^3), so a photon's
//! weight in the bias estimate, scaled like the flux (times pi R^2), is
//! 5/96 R^2 pi R^2 lap K_R = 35/192 (-90 t + 240 t^2 - 150 t^3): the same
//! at every radius. Its mean over the disk is 0 (a uniform density has no
//! bias).
//!
//! The disk kernel (weight 1) has no usable Laplacian: its bias weight is 0.
//!
//! Step 3 of an SPPM/PPM iteration: the deposit's weights (docs/design.md, "The iteration, step by step").

use sppm_proto::iteration::Kernel;

/// A kernel's weights (the kernel itself is the iteration's setting,
/// `sppm_proto::iteration::Kernel`).
pub trait KernelWeights {
    /// (flux weight, bias weight) of a photon at t = d / R in [0, 1].
    fn weights(self, t: f32) -> (f32, f32);
}

impl KernelWeights for Kernel {
    #[inline]
    fn weights(self, t: f32) -> (f32, f32) {
        match self {
            Kernel::Disk => (1.0, 0.0),
            Kernel::Smooth => {
                let t2 = t * t;
                let t3 = t2 * t;
                let s = 1.0 - 10.0 * t3 + 15.0 * t3 * t - 6.0 * t3 * t2;
                let lap = -90.0 * t + 240.0 * t2 - 150.0 * t3;
                // max: rounding leaves s a hair below 0 near t = 1.
                (3.5 * s.max(0.0), (35.0 / 192.0) * lap)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Mean over the unit disk of f(t): integral of f(t) 2 t dt, by the
    /// midpoint rule.
    fn disk_mean(f: impl Fn(f32) -> f64) -> f64 {
        let n = 100_000;
        (0..n)
            .map(|i| {
                let t = (i as f64 + 0.5) / n as f64;
                f(t as f32) * 2.0 * t / n as f64
            })
            .sum()
    }

    #[test]
    fn the_smooth_kernel_keeps_the_flux_and_sees_no_bias_in_a_uniform_field() {
        let k = Kernel::Smooth;
        assert!((disk_mean(|t| k.weights(t).0 as f64) - 1.0).abs() < 1e-6);
        assert!(disk_mean(|t| k.weights(t).1 as f64).abs() < 1e-6);
        // The second moment: 5/48 R^2 of the normalised kernel per axis,
        // i.e. the mean of w(t) t^2 / 2 over the disk.
        let mu2 = disk_mean(|t| k.weights(t).0 as f64 * (t * t) as f64 / 2.0);
        assert!((mu2 - 5.0 / 48.0).abs() < 1e-6, "{mu2}");
        assert!(k.weights(1.0).0.abs() < 1e-6);
        assert_eq!(Kernel::Disk.weights(0.7), (1.0, 0.0));
    }

    /// The bias weight against the Laplacian of a quadratic field: for
    /// L(y) = L0 + c |y|^2 (lap L = 4c), photons spread uniformly give a
    /// flux estimate biased by 5/96 R^2 * 4c; the bias weights' mean over
    /// the disk must say the same (per unit R^2).
    #[test]
    fn the_bias_weight_measures_the_kernel_bias_of_a_quadratic_field() {
        let k = Kernel::Smooth;
        let c = 0.3f64;
        // Density L0 + c R^2 t^2 with R = 1: the flux estimate's mean.
        let est = disk_mean(|t| k.weights(t).0 as f64 * (1.0 + c * (t * t) as f64));
        let bias_est = disk_mean(|t| k.weights(t).1 as f64 * (1.0 + c * (t * t) as f64));
        let true_bias = est - 1.0;
        assert!(
            (true_bias - 5.0 / 96.0 * 4.0 * c).abs() < 1e-6,
            "{true_bias}"
        );
        assert!(
            (bias_est - true_bias).abs() < 1e-6,
            "{bias_est} vs {true_bias}"
        );
    }
}
