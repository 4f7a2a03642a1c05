//! Sample statistics, one definition for the workspace (docs/model.md §12):
//! the standard deviation divides by n − 1 (the unbiased variance of a
//! sample), everywhere it is reported.

/// Arithmetic mean; `None` for an empty sample.
pub fn mean(xs: &[f64]) -> Option<f64> {
    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
}

/// Sample standard deviation (n − 1 in the denominator); `None` for fewer
/// than two values.
pub fn sd(xs: &[f64]) -> Option<f64> {
    let n = xs.len();
    if n < 2 {
        return None;
    }
    let m = xs.iter().sum::<f64>() / n as f64;
    Some((xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt())
}

/// Root mean square; `None` for an empty sample.
pub fn rms(xs: &[f64]) -> Option<f64> {
    (!xs.is_empty()).then(|| (xs.iter().map(|x| x * x).sum::<f64>() / xs.len() as f64).sqrt())
}

/// Largest absolute value; `None` for an empty sample.
pub fn max_abs(xs: &[f64]) -> Option<f64> {
    xs.iter().map(|x| x.abs()).reduce(f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_sample() {
        let xs = [1.0, -2.0, 3.0, 4.0];
        assert_eq!(mean(&xs), Some(1.5));
        // Σ(x − 1.5)² = 0.25 + 12.25 + 2.25 + 6.25 = 21; / 3 = 7.
        assert!((sd(&xs).unwrap() - 7.0_f64.sqrt()).abs() < 1e-15);
        assert!((rms(&xs).unwrap() - 7.5_f64.sqrt()).abs() < 1e-15);
        assert_eq!(max_abs(&xs), Some(4.0));
        assert_eq!(mean(&[]), None);
        assert_eq!(sd(&[2.0]), None);
    }
}
