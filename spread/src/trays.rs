//! The transverse row of collecting trays and the single-pass pattern.

use model::Error;

/// Most trays in one row (the check is `model::field::tray_count`).
pub use model::field::MAX_TRAYS;

/// A transverse row of `count` trays of side `size_m`, symmetric about the
/// centre line (tray `k` covers `[−count·size/2 + k·size, … + size)`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrayRow {
    pub size_m: f64,
    pub count: usize,
}

impl TrayRow {
    /// The row from `−span_m` to `+span_m` in trays of `size_m` (EN 13739-2:
    /// 0.5 m); the span must be a whole number of trays on each side.
    pub fn new(size_m: f64, span_m: f64) -> Result<TrayRow, Error> {
        let count = model::field::tray_count("trays", size_m, span_m)?;
        Ok(TrayRow { size_m, count })
    }

    /// Half the row's length, m.
    pub fn half_length_m(&self) -> f64 {
        self.count as f64 * self.size_m / 2.0
    }

    /// The centre of tray `k`, m.
    pub fn center_m(&self, k: usize) -> f64 {
        -self.half_length_m() + (k as f64 + 0.5) * self.size_m
    }

    /// The tray that `y_m` falls in, if any.
    pub fn tray_of(&self, y_m: f64) -> Option<usize> {
        let x = (y_m + self.half_length_m()) / self.size_m;
        (x >= 0.0 && x < self.count as f64).then(|| (x as usize).min(self.count - 1))
    }
}

/// A single-pass transverse pattern: the application rate in each tray of
/// a row, kg/m².
#[derive(Debug, Clone, PartialEq)]
pub struct Pattern {
    pub row: TrayRow,
    pub rate_kg_per_m2: Vec<f64>,
}

impl Pattern {
    /// The pattern of a steady flow of `mass_flow_kg_per_s` spread while
    /// driving at `forward_speed_m_s`, from a sample of landing points
    /// (`y` across, m) with weights (the mass each sample stands for, any
    /// unit). A tray collects, over the whole pass, the flow's share that
    /// lands in its band of `y`: rate = ṁ · share / (v · size). Samples that
    /// land off the row are lost mass, as in a real test.
    pub fn from_landings(
        row: TrayRow,
        landings: impl IntoIterator<Item = (f64, f64)>,
        mass_flow_kg_per_s: f64,
        forward_speed_m_s: f64,
    ) -> Pattern {
        let mut mass = vec![0.0; row.count];
        let mut total = 0.0;
        for (y, w) in landings {
            total += w;
            if let Some(k) = row.tray_of(y) {
                mass[k] += w;
            }
        }
        let scale = if total > 0.0 {
            mass_flow_kg_per_s / (total * forward_speed_m_s * row.size_m)
        } else {
            0.0
        };
        Pattern {
            row,
            rate_kg_per_m2: mass.into_iter().map(|m| m * scale).collect(),
        }
    }

    /// The mirror image about the centre line (the second disc of a pair,
    /// turning the other way).
    pub fn mirrored(&self) -> Pattern {
        let mut rate = self.rate_kg_per_m2.clone();
        rate.reverse();
        Pattern {
            row: self.row,
            rate_kg_per_m2: rate,
        }
    }

    /// The sum of two patterns on the same row (the two discs of a pair).
    pub fn plus(&self, other: &Pattern) -> Pattern {
        assert_eq!(self.row, other.row, "patterns on different rows");
        Pattern {
            row: self.row,
            rate_kg_per_m2: self
                .rate_kg_per_m2
                .iter()
                .zip(&other.rate_kg_per_m2)
                .map(|(a, b)| a + b)
                .collect(),
        }
    }

    /// The mass the row holds per metre of travel, kg/m (rate × tray width,
    /// summed): ṁ / v when every granule lands on the row.
    pub fn mass_per_metre_kg(&self) -> f64 {
        self.rate_kg_per_m2.iter().sum::<f64>() * self.row.size_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn row_geometry() {
        let row = TrayRow::new(0.5, 30.0).unwrap();
        assert_eq!(row.count, 120);
        assert_eq!(row.center_m(0), -29.75);
        assert_eq!(row.center_m(119), 29.75);
        assert_eq!(row.tray_of(-30.0), Some(0));
        assert_eq!(row.tray_of(0.0), Some(60));
        assert_eq!(row.tray_of(-0.01), Some(59));
        assert_eq!(row.tray_of(30.0), None);
        assert!(
            TrayRow::new(0.5, 30.2)
                .unwrap_err()
                .to_string()
                .contains("trays.span_m")
        );
        assert!(
            TrayRow::new(f64::NAN, 30.0)
                .unwrap_err()
                .to_string()
                .contains("trays.size_m")
        );
    }

    #[test]
    fn rates_conserve_the_mass_that_lands_on_the_row() {
        // 2 kg/s at 4 m/s leaves 0.5 kg per metre of travel; a quarter of
        // the samples' weight lands off the row.
        let row = TrayRow::new(0.5, 10.0).unwrap();
        let samples = [
            (-3.2, 1.0),
            (0.1, 2.0),
            (9.9, 1.0),
            (12.0, 1.0),
            (-40.0, 1.0),
        ];
        let p = Pattern::from_landings(row, samples, 2.0, 4.0);
        assert!((p.mass_per_metre_kg() - 0.5 * 4.0 / 6.0).abs() < 1e-12);
        // The 2-weight sample lands in tray 20 ([0, 0.5)): 2/6 of 0.5 kg/m over 0.5 m.
        assert!((p.rate_kg_per_m2[20] - (2.0 / 6.0) * 0.5 / 0.5).abs() < 1e-12);
        let m = p.mirrored();
        assert_eq!(m.rate_kg_per_m2[19], p.rate_kg_per_m2[20]);
    }
}
