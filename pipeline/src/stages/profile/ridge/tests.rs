//! The fast path against the plain reference: the same fit on exact and
//! noisy slices, from the reference's start and from a neighbour's; the
//! LDLᵀ solve against nalgebra's inverse.

use super::*;
use proptest::prelude::*;

/// `b + a exp(−(x − c)² / 2 s²)` at `x0 + k` plus `noise[k]`.
fn slice(x0: f64, p: [f64; 4], noise: &[f64]) -> Vec<f64> {
    let [b, a, c, s] = p;
    noise
        .iter()
        .enumerate()
        .map(|(k, e)| {
            let d = x0 + k as f64 - c;
            b + a * (-0.5 * d * d / (s * s)).exp() + e
        })
        .collect()
}

/// The two fits agree: the same minimum (centre and width to 1e-6, the
/// centre variance and the residual to 1e-6 relative), unless the
/// reference stopped short of it (its 50 iterations), where the fast one
/// must have the lower residual.
fn agree(r: &RidgeFit, f: &RidgeFit) -> bool {
    let same = (r.centre - f.centre).abs() < 1e-6
        && (r.width - f.width).abs() < 1e-6
        && ((r.centre_var_unit - f.centre_var_unit) / r.centre_var_unit).abs() < 1e-6
        && (r.ssr - f.ssr).abs() <= 1e-6 * r.ssr.max(1e-12);
    same || f.ssr < r.ssr
}

#[test]
fn exact_gaussian_recovered_as_by_the_reference() {
    let y = slice(20.0, [7.0, 42.0, 24.37, 1.3], &[0.0; 9]);
    let x: Vec<f64> = (0..9).map(|k| 20.0 + k as f64).collect();
    let f = fit_ridge_unit(20.0, &y, 24.0, 1.2).unwrap();
    assert!(
        (f.centre - 24.37).abs() < 1e-9 && (f.width - 1.3).abs() < 1e-9,
        "{f:?}"
    );
    assert!((f.amplitude - 42.0).abs() < 1e-8 && (f.offset - 7.0).abs() < 1e-8);
    let r = fit_ridge(&x, &y, 24.0, 1.2).unwrap();
    assert!(agree(&r, &f), "{r:?} {f:?}");
    // A dip or a flat slice: no ridge.
    let dip: Vec<f64> = y.iter().map(|v| 60.0 - v).collect();
    assert!(fit_ridge_unit(20.0, &dip, 24.0, 1.2).is_none());
    assert!(fit_ridge_unit(20.0, &[5.0; 9], 24.0, 1.2).is_none_or(|f| f.width > 3.9));
}

#[test]
fn ldlt_solve_matches_the_inverse() {
    let a = [
        [4.0, 1.0, 0.5, 0.2],
        [1.0, 3.0, 0.3, 0.1],
        [0.5, 0.3, 2.0, 0.4],
        [0.2, 0.1, 0.4, 1.5],
    ];
    let b = [1.0, -2.0, 0.5, 3.0];
    let m = Matrix4::from_fn(|i, j| a[i][j]);
    let want = m.try_inverse().unwrap() * Vector4::from(b);
    let got = cholesky_solve(&a, &b).unwrap();
    for k in 0..4 {
        assert!((got[k] - want[k]).abs() < 1e-12, "{got:?} {want:?}");
    }
    let mut indefinite = a;
    indefinite[3][3] = -1.0;
    assert!(cholesky_solve(&indefinite, &b).is_none());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// Noisy slices as the rendered streaks give them (amplitude 10–30
    /// noise sd, widths 0.8–2 px, centre anywhere within a pixel of the
    /// seed): the fast fit is the reference's, from the reference's start
    /// and from a neighbouring slice's fit.
    #[test]
    fn fast_fit_is_the_reference(
        b in 20.0f64..80.0,
        a in 10.0f64..30.0,
        dc in -1.0f64..1.0,
        s in 0.8f64..2.0,
        noise in proptest::collection::vec(-1.7f64..1.7, 9),
    ) {
        let (x0, seed) = (100.0, 104.3);
        let y = slice(x0, [b, a, seed + dc, s], &noise);
        let x: Vec<f64> = (0..9).map(|k| x0 + k as f64).collect();
        let r = fit_ridge(&x, &y, seed, 1.2);
        let f = fit_ridge_unit(x0, &y, seed, 1.2);
        match (r, f) {
            (Some(r), Some(f)) => prop_assert!(agree(&r, &f), "{:?} {:?}", r, f),
            (None, None) => {}
            (r, f) => prop_assert!(false, "reference {:?}, fast {:?}", r, f),
        }
        if let Some(r) = r {
            // A neighbour's fit as the start: offset, amplitude and width
            // a few per cent off, the centre 0.1 px.
            let start = [b * 1.02, a * 0.97, seed + dc + 0.1, s * 1.05];
            let g = fit_ridge_from(x0, &y, start);
            prop_assert!(g.is_some_and(|g| agree(&r, &g)), "{:?} {:?}", r, g);
        }
    }
}

/// `b + Σ a_j exp(−(x − c_j)² / 2 s_j²)` at `x0 + k`, k < n, plus `noise`.
fn pair_slice(x0: f64, b: f64, ridges: [(f64, f64, f64); 2], noise: &[f64]) -> Vec<f64> {
    noise
        .iter()
        .enumerate()
        .map(|(k, e)| {
            let x = x0 + k as f64;
            let g: f64 = ridges
                .iter()
                .map(|&(a, c, s)| a * (-0.5 * (x - c) * (x - c) / (s * s)).exp())
                .sum();
            b + g + e
        })
        .collect()
}

/// Two exact ridges 5.6 px apart, as the flat disc's 6 mm spheres throw
/// them side by side: the pair is recovered to rounding from seeds 0.3 px
/// off, where a lone Gaussian on the first one's ± 4 px leans 0.1 px and
/// more toward the second.
#[test]
fn pair_of_exact_ridges_recovered() {
    let (x0, b) = (100.0, 12.0);
    let ridges = [(40.0, 104.3, 1.6), (30.0, 109.9, 1.5)];
    let y = pair_slice(x0, b, ridges, &[0.0; 12]);
    let f = fit_ridge_pair(x0, &y, [104.0, 110.2], [1.2, 1.2]).unwrap();
    assert_eq!(f.dof, 12 - 7);
    for (r, &(a, c, s)) in f.ridges.iter().zip(&ridges) {
        assert!(
            (r.centre - c).abs() < 1e-6 && (r.width - s).abs() < 1e-6,
            "{r:?}"
        );
        assert!((r.amplitude - a).abs() < 1e-5 && (r.offset - b).abs() < 1e-5);
        assert!(r.centre_var_unit > 0.0 && r.ssr < 1e-12);
    }
    let lone = fit_ridge_unit(x0, &y[..9], 104.3, 1.2).unwrap();
    assert!(lone.centre - 104.3 > 0.1, "{lone:?}");
}

/// The pair's centre variances are the fit's own: over 400 noisy slices
/// (a fixed seed; noise sd 1.5 grey levels, amplitudes 20–45, widths
/// 1.1–1.8 px, 4.5–8 px apart) the first ridge's centre errors over their
/// sd √(σ² var_unit) have an sd within [0.8, 1.25] and a mean under 0.15,
/// and no fit fails.
#[test]
fn pair_centre_sd_is_honest() {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal, Uniform};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(10);
    let noise = Normal::new(0.0, 1.5).unwrap();
    let u = Uniform::new(0.0, 1.0).unwrap();
    let mut z = Vec::new();
    for _ in 0..400 {
        let mut draw = |lo: f64, hi: f64| lo + (hi - lo) * u.sample(&mut rng);
        let (a1, a2) = (draw(20.0, 45.0), draw(20.0, 45.0));
        let (s1, s2) = (draw(1.1, 1.8), draw(1.1, 1.8));
        let (c1, gap) = (draw(103.5, 104.5), draw(4.5, 8.0));
        let n = (4.0 + gap + 2.0).round() as usize + 5;
        let e: Vec<f64> = (0..n).map(|_| noise.sample(&mut rng)).collect();
        let y = pair_slice(100.0, 15.0, [(a1, c1, s1), (a2, c1 + gap, s2)], &e);
        let f = fit_ridge_pair(100.0, &y, [c1.round(), c1 + gap], [1.2, 1.2]).unwrap();
        let r = f.ridges[0];
        z.push((r.centre - c1) / (1.5f64.powi(2) * r.centre_var_unit).sqrt());
    }
    let mean = z.iter().sum::<f64>() / z.len() as f64;
    let sd = (z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (z.len() - 1) as f64).sqrt();
    assert!(
        (0.8..=1.25).contains(&sd) && mean.abs() < 0.15,
        "z mean {mean}, sd {sd}"
    );
}
