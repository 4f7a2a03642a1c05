//! Summary statistics of error samples, as `report.json` writes them: the
//! workspace's one definition (`model::stats`, docs/model.md §12), with
//! zeros where a statistic is undefined, since JSON has no NaN.

use model::stats;
use serde::{Deserialize, Serialize};

/// Mean, standard deviation, RMS and largest magnitude of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct ErrorStats {
    /// Number of samples.
    pub n: usize,
    /// Arithmetic mean (signed).
    pub mean: f64,
    /// Sample standard deviation (n − 1 in the denominator; 0 for n < 2).
    pub std: f64,
    /// Root mean square.
    pub rms: f64,
    /// Largest absolute value.
    pub max_abs: f64,
}

impl ErrorStats {
    /// Statistics of `xs`; all zero for an empty sample.
    pub fn of(xs: &[f64]) -> Self {
        let (Some(mean), Some(rms)) = (stats::mean(xs), stats::rms(xs)) else {
            return ErrorStats::default();
        };
        ErrorStats {
            n: xs.len(),
            mean,
            std: stats::sd(xs).unwrap_or(0.0),
            rms,
            // `f64::max` skips NaN, so only an all-NaN sample gives NaN
            // here: report it as 0, like the other undefined statistics.
            max_abs: stats::max_abs(xs).filter(|m| !m.is_nan()).unwrap_or(0.0),
        }
    }
}

/// An angle difference in degrees wrapped to [−180°, 180°): how θ_vane
/// errors are reported and compared.
pub fn wrap_deg(d: f64) -> f64 {
    (d + 180.0).rem_euclid(360.0) - 180.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_sample() {
        let s = ErrorStats::of(&[1.0, -2.0, 3.0, 4.0]);
        assert_eq!(s.n, 4);
        assert!((s.mean - 1.5).abs() < 1e-15);
        // Σ(x − 1.5)² = 0.25 + 12.25 + 2.25 + 6.25 = 21; / 3 = 7.
        assert!((s.std - 7.0_f64.sqrt()).abs() < 1e-15);
        assert!((s.rms - (30.0_f64 / 4.0).sqrt()).abs() < 1e-15);
        assert_eq!(s.max_abs, 4.0);
    }

    #[test]
    fn undefined_statistics_are_zero() {
        assert_eq!(ErrorStats::of(&[]), ErrorStats::default());
        let one = ErrorStats::of(&[-2.5]);
        assert_eq!((one.n, one.mean, one.std), (1, -2.5, 0.0));
        assert_eq!((one.rms, one.max_abs), (2.5, 2.5));
        assert_eq!(ErrorStats::of(&[f64::NAN]).max_abs, 0.0);
        // A NaN among numbers does not hide their largest magnitude.
        assert_eq!(ErrorStats::of(&[f64::NAN, -3.0, 1.0]).max_abs, 3.0);
    }

    /// The former hand-written formulas, kept as the reference: the report
    /// numbers must not move by a bit when the statistics come from `model`.
    #[test]
    fn bit_identical_to_the_plain_formulas() {
        let xs: Vec<f64> = (0..97)
            .map(|i| ((i * 37 % 101) as f64 - 50.3) * 0.0173 + 1e-3 * (i as f64).sin())
            .collect();
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        let rms = (xs.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
        let max_abs = xs.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        let s = ErrorStats::of(&xs);
        assert_eq!(s.mean.to_bits(), mean.to_bits());
        assert_eq!(s.std.to_bits(), var.sqrt().to_bits());
        assert_eq!(s.rms.to_bits(), rms.to_bits());
        assert_eq!(s.max_abs.to_bits(), max_abs.to_bits());
    }
}
