//! A disc's fan: where its granules land across the driving direction.
//! The centroid is the mass-weighted mean landing `y` and the width the
//! mass-weighted standard deviation, with the reliability-weights
//! correction (Σw − Σw²/Σw in the denominator), which is the sample sd
//! (n − 1) of `model::stats` when all weights are equal.

use serde::Serialize;

/// A fan's centroid and width, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Fan {
    /// Mass-weighted mean landing `y` (tractor frame, left positive), m.
    pub centroid_m: f64,
    /// Mass-weighted standard deviation of the landing `y`, m.
    pub width_m: f64,
}

impl Fan {
    /// The fan of landings `(y, weight)`; `None` for fewer than two
    /// samples or no positive weight.
    pub fn of(samples: impl IntoIterator<Item = (f64, f64)>) -> Option<Fan> {
        let samples: Vec<(f64, f64)> = samples.into_iter().collect();
        let w: f64 = samples.iter().map(|s| s.1).sum();
        if samples.len() < 2 || w <= 0.0 {
            return None;
        }
        let w2: f64 = samples.iter().map(|s| s.1 * s.1).sum();
        let mean = samples.iter().map(|(y, wi)| y * wi).sum::<f64>() / w;
        let ss: f64 = samples.iter().map(|(y, wi)| wi * (y - mean).powi(2)).sum();
        let denom = w - w2 / w;
        (denom > 0.0).then(|| Fan {
            centroid_m: mean,
            width_m: (ss / denom).sqrt(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_weights_give_the_sample_sd() {
        // 1, −2, 3, 4: mean 1.5, Σ(y − 1.5)² = 21, sd = √(21 / 3).
        let f = Fan::of([1.0, -2.0, 3.0, 4.0].map(|y| (y, 0.25))).unwrap();
        assert!((f.centroid_m - 1.5).abs() < 1e-15);
        assert!((f.width_m - 7.0_f64.sqrt()).abs() < 1e-14);
    }

    #[test]
    fn a_weight_counts_as_repeated_mass() {
        // Weights 1, 3 on y = 0, 4: mean 3; Σw(y − 3)² = 9 + 3 = 12;
        // Σw − Σw²/Σw = 4 − 10/4 = 1.5; sd = √8.
        let f = Fan::of([(0.0, 1.0), (4.0, 3.0)]).unwrap();
        assert!((f.centroid_m - 3.0).abs() < 1e-15);
        assert!((f.width_m - 8.0_f64.sqrt()).abs() < 1e-14);
        assert!(Fan::of([(1.0, 1.0)]).is_none());
        assert!(Fan::of([(1.0, 0.0), (2.0, 0.0)]).is_none());
    }
}
