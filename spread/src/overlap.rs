//! Overlapped patterns, their CV, and the working width (EN 13739-2).
//!
//! Racetrack: `A(y) = Σⱼ T(y − jW)`, period W. To and fro: every other pass
//! is mirrored, `A(y) = Σⱼ T((−1)ʲ (y − jW))`, period 2W, so both gaps
//! between passes count. With W a whole number `n` of trays both are sums of
//! tray values: `A_k = Σⱼ T[k − j n]` and, for odd `j`, the mirrored tray
//! `T[count − 1 − k + j n]`.

use serde::Serialize;

use crate::trays::Pattern;
use model::Error;

/// How adjacent passes are driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Round and round: every pass in the same direction.
    Racetrack,
    /// Back and forth: every other pass mirrored.
    ToAndFro,
}

/// The number of trays in a working width, checked.
pub fn trays_per_width(p: &Pattern, width_m: f64) -> Result<usize, Error> {
    let n = width_m / p.row.size_m;
    let ok = width_m.is_finite() && n >= 0.5 && (n - n.round()).abs() < 1e-9;
    if !ok {
        return Err(Error::invalid(
            "working_width_m",
            width_m,
            format!("a positive whole number of {} m trays", p.row.size_m),
        ));
    }
    Ok(n.round() as usize)
}

/// The overlapped pattern over one period (W racetrack, 2W to and fro),
/// starting at tray 0 of the row, kg/m².
pub fn overlapped(p: &Pattern, width_m: f64, mode: Mode) -> Result<Vec<f64>, Error> {
    let n = trays_per_width(p, width_m)? as i64;
    let t = &p.rate_kg_per_m2;
    let count = t.len() as i64;
    let at = |i: i64| {
        if (0..count).contains(&i) {
            t[i as usize]
        } else {
            0.0
        }
    };
    // Every pass whose pattern can reach the period: |j| n ≤ count + 2n.
    let reach = count / n + 3;
    let period = match mode {
        Mode::Racetrack => n,
        Mode::ToAndFro => 2 * n,
    };
    Ok((0..period)
        .map(|k| {
            (-reach..=reach)
                .map(|j| match mode {
                    Mode::Racetrack => at(k - j * n),
                    Mode::ToAndFro if j.rem_euclid(2) == 0 => at(k - j * n),
                    Mode::ToAndFro => at(count - 1 - k + j * n),
                })
                .sum()
        })
        .collect())
}

/// CV = 100 · s / x̄, the sample standard deviation (n − 1) over the mean;
/// `None` for fewer than two trays or a zero mean.
pub fn cv_pct(values: &[f64]) -> Option<f64> {
    let mean = model::stats::mean(values)?;
    let sd = model::stats::sd(values)?;
    (mean > 0.0).then(|| 100.0 * sd / mean)
}

/// One row of `cv.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CvPoint {
    pub working_width_m: f64,
    pub cv_racetrack_pct: Option<f64>,
    pub cv_to_and_fro_pct: Option<f64>,
}

/// CV against working width, both driving modes.
pub fn cv_curve(p: &Pattern, widths_m: &[f64]) -> Result<Vec<CvPoint>, Error> {
    widths_m
        .iter()
        .map(|&w| {
            Ok(CvPoint {
                working_width_m: w,
                cv_racetrack_pct: cv_pct(&overlapped(p, w, Mode::Racetrack)?),
                cv_to_and_fro_pct: cv_pct(&overlapped(p, w, Mode::ToAndFro)?),
            })
        })
        .collect()
}

fn cv_of(c: &CvPoint, mode: Mode) -> Option<f64> {
    match mode {
        Mode::Racetrack => c.cv_racetrack_pct,
        Mode::ToAndFro => c.cv_to_and_fro_pct,
    }
}

/// Every maximal run of consecutive evaluated widths with CV ≤ `limit_pct`
/// (EN 13739: 15 %), as `[first, last]` widths; there may be several.
pub fn admissible_intervals(curve: &[CvPoint], mode: Mode, limit_pct: f64) -> Vec<[f64; 2]> {
    let mut out: Vec<[f64; 2]> = Vec::new();
    let mut open = false;
    for c in curve {
        let ok = cv_of(c, mode).is_some_and(|v| v <= limit_pct);
        match (ok, open) {
            (true, true) => out.last_mut().unwrap()[1] = c.working_width_m,
            (true, false) => out.push([c.working_width_m; 2]),
            _ => {}
        }
        open = ok;
    }
    out
}

/// The working width: the largest evaluated width with CV ≤ `limit_pct`.
pub fn working_width(curve: &[CvPoint], mode: Mode, limit_pct: f64) -> Option<f64> {
    admissible_intervals(curve, mode, limit_pct)
        .last()
        .map(|i| i[1])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trays::TrayRow;
    use proptest::prelude::*;

    fn pattern(size: f64, rate: Vec<f64>) -> Pattern {
        Pattern {
            row: TrayRow {
                size_m: size,
                count: rate.len(),
            },
            rate_kg_per_m2: rate,
        }
    }

    #[test]
    fn hand_computed_example() {
        // T = 1..6 on 1 m trays, W = 2 m.
        // Racetrack: A = [1+3+5, 2+4+6] = [9, 12]; x̄ = 10.5, s = √(2 · 1.5²) = 2.1213;
        // CV = 20.2031 %.
        let p = pattern(1.0, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(
            overlapped(&p, 2.0, Mode::Racetrack).unwrap(),
            vec![9.0, 12.0]
        );
        let cv = cv_pct(&[9.0, 12.0]).unwrap();
        assert!((cv - 100.0 * (4.5_f64).sqrt() / 10.5).abs() < 1e-12);
        // To and fro, period 4: A_k = Σ_even T[k − 2j] + Σ_odd T[5 − k + 2j]:
        // A_0 = T0 + T4 + T3 = 10, A_1 = T1 + T5 + T2 = 11,
        // A_2 = T2 + T1 + T5 = 11, A_3 = T3 + T0 + T4 = 10.
        assert_eq!(
            overlapped(&p, 2.0, Mode::ToAndFro).unwrap(),
            vec![10.0, 11.0, 11.0, 10.0]
        );
        // x̄ = 10.5, s = √(4 · 0.25 / 3); CV = 5.4986 %.
        let cv = cv_pct(&[10.0, 11.0, 11.0, 10.0]).unwrap();
        assert!((cv - 100.0 * (1.0_f64 / 3.0).sqrt() / 10.5).abs() < 1e-12);
    }

    #[test]
    fn uniform_pattern_has_cv_zero_at_any_width() {
        // Uniform over a 40 m row: the passes tile the row exactly when W
        // divides it, and then every point gets the same number of passes.
        let p = pattern(0.5, vec![3.0; 80]);
        for w in [1.0, 2.5, 8.0, 10.0, 20.0, 40.0] {
            for mode in [Mode::Racetrack, Mode::ToAndFro] {
                let a = overlapped(&p, w, mode).unwrap();
                assert!(cv_pct(&a).unwrap() < 1e-12, "{w} {mode:?}");
                assert!(a.iter().all(|v| (v - 3.0 * 40.0 / w).abs() < 1e-9));
            }
        }
        // A width that does not tile the row leaves a seam.
        assert!(cv_pct(&overlapped(&p, 12.0, Mode::Racetrack).unwrap()).unwrap() > 1.0);
    }

    #[test]
    fn triangle_overlapped_at_half_its_base_is_flat() {
        // Base 2B = 24 m: hats one base apart sum to one everywhere.
        let row = TrayRow::new(0.5, 30.0).unwrap();
        let b = 12.0;
        let rate = (0..row.count)
            .map(|k| (1.0 - row.center_m(k).abs() / b).max(0.0))
            .collect();
        let p = Pattern {
            row,
            rate_kg_per_m2: rate,
        };
        for mode in [Mode::Racetrack, Mode::ToAndFro] {
            let a = overlapped(&p, b, mode).unwrap();
            assert!(cv_pct(&a).unwrap() < 1e-12, "{mode:?}");
            assert!(a.iter().all(|v| (v - 1.0).abs() < 1e-12));
        }
        // Away from W = B it is not flat.
        assert!(cv_pct(&overlapped(&p, 15.0, Mode::Racetrack).unwrap()).unwrap() > 5.0);
    }

    #[test]
    fn intervals_and_working_width() {
        let c = |w, r| CvPoint {
            working_width_m: w,
            cv_racetrack_pct: Some(r),
            cv_to_and_fro_pct: None,
        };
        let curve = [
            c(5.0, 20.0),
            c(6.0, 10.0),
            c(7.0, 14.0),
            c(8.0, 16.0),
            c(9.0, 12.0),
            c(10.0, 30.0),
        ];
        assert_eq!(
            admissible_intervals(&curve, Mode::Racetrack, 15.0),
            vec![[6.0, 7.0], [9.0, 9.0]]
        );
        assert_eq!(working_width(&curve, Mode::Racetrack, 15.0), Some(9.0));
        assert_eq!(working_width(&curve, Mode::ToAndFro, 15.0), None);
        let p = pattern(0.5, vec![1.0; 10]);
        assert!(
            overlapped(&p, 1.2, Mode::Racetrack)
                .unwrap_err()
                .to_string()
                .contains("working_width_m")
        );
    }

    proptest! {
        #[test]
        fn the_overlapped_mean_conserves_mass(
            rate in proptest::collection::vec(0.0..5.0f64, 4..120),
            n in 1usize..40,
        ) {
            // The mean over one period is the mass per metre of travel over W.
            let p = pattern(0.5, rate);
            let w = n as f64 * 0.5;
            let expected = p.mass_per_metre_kg() / w;
            for mode in [Mode::Racetrack, Mode::ToAndFro] {
                let a = overlapped(&p, w, mode).unwrap();
                let mean = a.iter().sum::<f64>() / a.len() as f64;
                prop_assert!((mean - expected).abs() <= 1e-9 * expected.max(1e-300), "{mode:?} {mean} {expected}");
            }
        }
    }
}
