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

/// Parameters and normal matrix of the plain pair fit, on nalgebra's types.
type RP7 = nalgebra::SVector<f64, 7>;
type RM7 = nalgebra::SMatrix<f64, 7, 7>;

/// The plain pair fit [`fit_ridge_pair`] is held to: the same
/// Levenberg–Marquardt steps from the same start, every exponential
/// taken, nalgebra's Cholesky and inverse.
fn pair_reference(x0: f64, y: &[f64], c0: [f64; 2], s0: [f64; 2]) -> Option<RidgePair> {
    let n = y.len();
    if n < 9 {
        return None;
    }
    // The offset from the window's darkest sample (an end may lie on the
    // neighbour's flank), each amplitude from the sample nearest its centre.
    let b0 = y.iter().copied().fold(f64::INFINITY, f64::min);
    let amp = |c: f64| {
        let at = ((c - x0).round().max(0.0) as usize).min(n - 1);
        (y[at] - b0).max(1e-3)
    };
    let mut p = RP7::from([b0, amp(c0[0]), c0[0], s0[0], amp(c0[1]), c0[1], s0[1]]);
    let eval = |p: &RP7| -> (RM7, RP7, f64) {
        let (mut up, mut jtr, mut ss) = ([[0.0; 7]; 7], [0.0; 7], 0.0);
        for (i, &yi) in y.iter().enumerate() {
            let x = x0 + i as f64;
            let mut f = p[0];
            let mut j = [0.0; 7];
            j[0] = 1.0;
            for r in 0..2 {
                let (a, c, s) = (p[1 + 3 * r], p[2 + 3 * r], p[3 + 3 * r]);
                let (d, s2) = (x - c, s * s);
                let e = (-0.5 * d * d / s2).exp();
                f += a * e;
                j[1 + 3 * r] = e;
                j[2 + 3 * r] = a * e * d / s2;
                j[3 + 3 * r] = a * e * d * d / (s2 * s);
            }
            let res = yi - f;
            for a in 0..7 {
                jtr[a] += j[a] * res;
                for b in a..7 {
                    up[a][b] += j[a] * j[b];
                }
            }
            ss += res * res;
        }
        let jtj = RM7::from_fn(|a, b| if a <= b { up[a][b] } else { up[b][a] });
        (jtj, RP7::from(jtr), ss)
    };
    let (mut jtj, mut jtr, mut ss) = eval(&p);
    // Nearly Gauss–Newton from the start: the start is the lone fit's
    // centre and width and the partner's seed, close to the minimum.
    let mut mu = 1e-6;
    let mut converged = false;
    for _ in 0..PAIR_ITERATIONS {
        let mut a = jtj;
        for d in 0..7 {
            a[(d, d)] *= 1.0 + mu;
        }
        let step = a.cholesky()?.solve(&jtr);
        let q = p + step;
        let (jtj_q, jtr_q, ss_q) = eval(&q);
        let small = [2, 3, 5, 6].iter().all(|&d| step[d].abs() < PAIR_STEP_TOL);
        if ss_q.is_finite() && ss_q <= ss && q[3] > 0.0 && q[6] > 0.0 {
            (p, jtj, jtr, ss) = (q, jtj_q, jtr_q, ss_q);
            mu = (mu * 0.3).max(1e-9);
            if p[3] > WIDTH_GIVE_UP || p[6] > WIDTH_GIVE_UP {
                return None;
            }
            if small {
                converged = true;
                break;
            }
        } else {
            // A step this small that does not descend is at the minimum
            // to rounding: raising the damping would only shrink it.
            mu *= 10.0;
            if mu > 1e8 || small {
                converged = true;
                break;
            }
        }
    }
    if !converged {
        return None;
    }
    let cov = jtj.try_inverse()?;
    let ridge = |r: usize| {
        accepted(
            [p[0], p[1 + 3 * r], p[2 + 3 * r], p[3 + 3 * r]],
            cov[(2 + 3 * r, 2 + 3 * r)],
            ss,
        )
    };
    Some(RidgePair {
        ridges: [ridge(0)?, ridge(1)?],
        dof: n - 7,
    })
}

/// Two ridges as close or as far apart as the twins' and the partners'
/// (0.8–7 px), under noise: the fast pair fit is the plain one (the same
/// minimum to 1e-6 in every centre and width, the centre variances and
/// the residual to 1e-6 relative, or both without a fit), from starts
/// 0.3 px off.
#[test]
fn fast_pair_is_the_reference() {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal, Uniform};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(35);
    let noise = Normal::new(0.0, 1.5).unwrap();
    let u = Uniform::new(0.0, 1.0).unwrap();
    let (mut both, mut neither) = (0, 0);
    for _ in 0..600 {
        let mut draw = |lo: f64, hi: f64| lo + (hi - lo) * u.sample(&mut rng);
        let (a1, a2) = (draw(15.0, 45.0), draw(15.0, 45.0));
        let (s1, s2) = (draw(0.8, 1.8), draw(0.8, 1.8));
        let (c1, gap) = (draw(104.5, 105.5), draw(0.8, 7.0));
        let e: Vec<f64> = (0..13).map(|_| noise.sample(&mut rng)).collect();
        let y = pair_slice(100.0, 15.0, [(a1, c1, s1), (a2, c1 + gap, s2)], &e);
        let start = [c1 - 0.3, c1 + gap + 0.3];
        let (r, f) = (
            pair_reference(100.0, &y, start, [1.2, 1.2]),
            fit_ridge_pair(100.0, &y, start, [1.2, 1.2]),
        );
        match (r, f) {
            (Some(r), Some(f)) => {
                both += 1;
                assert_eq!(r.dof, f.dof);
                for (a, b) in r.ridges.iter().zip(&f.ridges) {
                    assert!(
                        (a.centre - b.centre).abs() < 1e-6
                            && (a.width - b.width).abs() < 1e-6
                            && ((a.centre_var_unit - b.centre_var_unit) / a.centre_var_unit).abs()
                                < 1e-6
                            && (a.ssr - b.ssr).abs() <= 1e-6 * a.ssr,
                        "{a:?} {b:?}"
                    );
                }
            }
            (None, None) => neither += 1,
            (r, f) => panic!("reference {r:?}, fast {f:?}"),
        }
    }
    // Both outcomes are exercised.
    assert!(both > 300 && neither > 10, "{both} {neither}");
}
