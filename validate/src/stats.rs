//! Summary statistics of error samples, in a fixed order so reports are
//! byte-identical from run to run.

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
        let n = xs.len();
        if n == 0 {
            return ErrorStats::default();
        }
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = if n > 1 {
            xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64
        } else {
            0.0
        };
        let rms = (xs.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt();
        let max_abs = xs.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        ErrorStats {
            n,
            mean,
            std: var.sqrt(),
            rms,
            max_abs,
        }
    }
}

/// Mean of a sample, 0 when empty.
pub fn mean(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        0.0
    } else {
        xs.iter().sum::<f64>() / xs.len() as f64
    }
}

/// Sample standard deviation, 0 for fewer than two samples.
pub fn std_dev(xs: &[f64]) -> f64 {
    ErrorStats::of(xs).std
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
        assert_eq!(ErrorStats::of(&[]).n, 0);
    }
}
