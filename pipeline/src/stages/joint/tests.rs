//! Known answers on tiny literal images (ridges drawn by the test's own
//! formula: point samples of `10 + Σ a exp(−d² / 2σ²)` at pixel centres,
//! d the distance to each ridge), the Schur step against its dense
//! reference, and proptests of the joint fit against the truth and
//! against the single-ridge profile fit.

use nalgebra::Point2;
use proptest::prelude::*;

use super::fit::{Active, NA, NG, NS, Params, Window, fit, step, step_dense};
use super::*;
use crate::stages::profile::profile_line;
use crate::stages::rectify::Plane;
use model::camera::{Distortion, IdealPixel, Intrinsics, Lens};
use model::frame::{DiscPoint, Sense};
use model::seed::SplitMix;

const W: u32 = 160;
const H: u32 = 48;

fn pixels() -> PlanePixels {
    PlanePixels {
        lens: Lens {
            width_px: W,
            height_px: H,
            intrinsics: Intrinsics {
                fx_px: 500.0,
                fy_px: 500.0,
                cx_px: 80.0,
                cy_px: 24.0,
            },
            distortion: Distortion::NONE,
        },
        plane: Plane::none(),
    }
}

/// The frame about A = (−200, −300): ridges moving to +u are outward.
fn frame() -> DiscFrame {
    DiscFrame::new(IdealPixel(Point2::new(-200.0, -300.0)), Sense::Ccw)
}

/// A ridge of the image: v = v0 + m (u − 80) over u in [u_lo, u_hi],
/// amplitude `a`, σ 1.1 px.
#[derive(Debug, Clone, Copy)]
struct Ridge {
    v0: f64,
    m: f64,
    a: f64,
    u: (f64, f64),
}

fn ridge(v0: f64, deg: f64) -> Ridge {
    Ridge {
        v0,
        m: deg.to_radians().tan(),
        a: 50.0,
        u: (0.0, W as f64),
    }
}

/// The image of the ridges (distance to the segment's line, the segment
/// cut square at its ends), σ 1.1 px, with optional noise of sd `noise`.
fn image(ridges: &[Ridge], noise: f64, seed: u64) -> GrayImage {
    image_sigma(ridges, 1.1, noise, seed)
}

/// [`image`] with ridges `sigma` px wide.
fn image_sigma(ridges: &[Ridge], sigma: f64, noise: f64, seed: u64) -> GrayImage {
    let mut img = GrayImage::filled(W, H, 10.0);
    let mut rng = SplitMix(seed);
    for v in 0..H {
        for u in 0..W {
            let (uf, vf) = (u as f64, v as f64);
            let mut x = 0.0;
            for r in ridges {
                if uf >= r.u.0 && uf <= r.u.1 {
                    let d = (vf - r.v0 - r.m * (uf - 80.0)) / (1.0 + r.m * r.m).sqrt();
                    x += r.a * (-0.5 * d * d / (sigma * sigma)).exp();
                }
            }
            if noise > 0.0 {
                x += noise * crate::synth::normal(&mut rng);
            }
            img.data[(v * W + u) as usize] += x as f32;
        }
    }
    img
}

/// The ridge as a line of the frame.
fn frame_line(r: &Ridge) -> PolarLine {
    let f = frame();
    let p = f.from_ideal(IdealPixel(Point2::new(80.0, r.v0)));
    let q = f.from_ideal(IdealPixel(Point2::new(90.0, r.v0 + 10.0 * r.m)));
    let d = (q.0 - p.0).normalize();
    let theta = (-d.x).atan2(d.y).rem_euclid(std::f64::consts::TAU);
    PolarLine::new(theta, p.0.x * theta.cos() + p.0.y * theta.sin())
}

/// A fitted line seeded at `line`, over image columns `u`.
fn seeded(line: PolarLine, u: (f64, f64)) -> FittedLine {
    let f = frame();
    let at = |uc: f64| {
        let p = f.from_ideal(IdealPixel(Point2::new(uc, 0.0)));
        let n = line.line.normal;
        let t = (p.0.x * n.x + p.0.y * n.y - line.rho()) / n.y;
        line.line.along(DiscPoint(Point2::new(p.0.x, p.0.y - t)))
    };
    let (a, b) = (at(u.0), at(u.1));
    FittedLine {
        line,
        members: Vec::new(),
        lam_min: a.min(b),
        lam_max: a.max(b),
        rms_px: 0.0,
    }
}

/// The joint fit of `seeds` (image columns 2 … W − 3) on `img`.
fn resolve_on(img: &GrayImage, seeds: &[PolarLine]) -> Vec<Resolved> {
    let lines: Vec<FittedLine> = seeds
        .iter()
        .map(|&l| seeded(l, (2.0, W as f64 - 3.0)))
        .collect();
    let px = pixels();
    let f = frame();
    let outside = Neighbours::default();
    let cut = Cut {
        image: img,
        px: &px,
        frame: &f,
        by_column: true,
        outside: &outside,
    };
    let group: Vec<usize> = (0..lines.len()).collect();
    resolve(&cut, &lines, &group, &[]).expect("resolved")
}

/// Angle (degrees) and offset (pixels, at the image's centre column) of a
/// resolved line from a true ridge.
fn error(l: &PolarLine, r: &Ridge) -> (f64, f64) {
    let t = frame_line(r);
    let dt = (l.theta_t - t.theta_t).to_degrees();
    let p = frame().from_ideal(IdealPixel(Point2::new(80.0, r.v0)));
    (dt, l.line.distance(p))
}

/// Each truth ridge's nearest resolved line, with its error.
fn matched(out: &[Resolved], truth: &[Ridge]) -> Vec<(f64, f64)> {
    truth
        .iter()
        .map(|r| {
            out.iter()
                .map(|x| error(&x.line.line, r))
                .min_by(|a, b| (a.0.abs() + a.1.abs()).total_cmp(&(b.0.abs() + b.1.abs())))
                .unwrap()
        })
        .collect()
}

/// Two ridges crossing at the image's centre at 1°, 2° and 4°, seeded
/// 0.3° and 0.3 px off: both recovered, to 0.01° and 0.02 px (the f32
/// image and the truncated window tails; the ridges are noise-free).
#[test]
fn crossing_pairs_at_one_two_four_degrees() {
    for deg in [1.0, 2.0, 4.0] {
        let truth = [ridge(24.0, 8.0), ridge(24.0, 8.0 + deg)];
        let img = image(&truth, 0.0, 0);
        let seeds: Vec<PolarLine> = truth
            .iter()
            .map(|r| {
                frame_line(&Ridge {
                    v0: r.v0 + 0.3,
                    m: (r.m.atan() + 0.3f64.to_radians()).tan(),
                    ..*r
                })
            })
            .collect();
        let out = resolve_on(&img, &seeds);
        assert_eq!(out.len(), 2, "{deg}°: {} lines", out.len());
        for (dt, dr) in matched(&out, &truth) {
            assert!(
                dt.abs() < 0.01 && dr.abs() < 0.02,
                "{deg}°: dθ {dt}°, dρ {dr} px"
            );
        }
    }
}

/// One ridge: the joint fit (K = 1) and the profile fit give the same
/// line on a noise-free ridge, to 1e-3° and 1e-3 px.
#[test]
fn single_ridge_equals_the_profile_fit() {
    let r = ridge(23.37, 11.0);
    let img = image(&[r], 0.0, 0);
    let seed = seeded(frame_line(&Ridge { v0: 23.6, ..r }), (2.0, W as f64 - 3.0));
    let (single, _, _) = profiled(&img, &seed);
    let out = resolve_on(&img, &[seed.line]);
    assert_eq!(out.len(), 1);
    let j = out[0].line.line;
    let dt = (j.theta_t - single.theta_t).to_degrees();
    assert!(
        dt.abs() < 1e-3 && (j.rho() - single.rho()).abs() < 1e-3,
        "dθ {dt}°"
    );
}

/// A small problem in slice coordinates: two ridges crossing, 40 windows.
fn problem() -> (Vec<Window>, Params) {
    let mut windows = Vec::new();
    for k in 0..40 {
        let t = (k as f64 - 19.5) / 19.5;
        let (c1, c2) = (10.0 + 0.02 * k as f64, 11.0 - 0.03 * k as f64);
        let y = (0..14)
            .map(|i| {
                let x = 4.0 + i as f64;
                3.0 + 40.0 * (-0.5 * (x - c1).powi(2) / 1.44).exp()
                    + 30.0 * (-0.5 * (x - c2).powi(2) / 1.0).exp()
            })
            .collect();
        windows.push(Window {
            x0: 4.0,
            y,
            active: vec![
                Active {
                    ridge: 0,
                    seed: c1 + 0.3,
                    t,
                },
                Active {
                    ridge: 1,
                    seed: c2 - 0.2,
                    t,
                },
            ],
        });
    }
    let p = Params {
        global: vec![
            [0.0, 0.1, 0.0, 1.3, 35.0, 36.0, 37.0, 38.0],
            [0.1, 0.0, 0.05, 1.1, 35.0, 34.0, 33.0, 32.0],
        ],
        local: vec![vec![2.0]; 40],
    };
    (windows, p)
}

/// The Schur-complement step equals the dense reference's.
#[test]
fn schur_step_equals_dense_step() {
    let (w, p) = problem();
    for mu in [0.0, 1e-3, 1.0] {
        let (a, b) = (step(&w, &p, mu).unwrap(), step_dense(&w, &p, mu).unwrap());
        for (x, y) in a.global.iter().zip(&b.global) {
            for k in 0..NG {
                assert!((x[k] - y[k]).abs() < 1e-9, "μ {mu}: {x:?} vs {y:?}");
            }
        }
        for (x, y) in a.local.iter().flatten().zip(b.local.iter().flatten()) {
            assert!((x - y).abs() < 1e-7, "μ {mu}: {x} vs {y}");
        }
    }
    // And the fit converges to the drawn ridges: δ = −0.3, +0.2, widths
    // 1.2 and 1.0, amplitudes 40 and 30 at every node, background 3.
    let f = fit(&w, &p.global, 60).unwrap();
    let g = &f.params.global;
    assert!(
        (g[0][0] + 0.3).abs() < 1e-6 && (g[1][0] - 0.2).abs() < 1e-6,
        "{g:?}"
    );
    assert!(
        (g[0][3] - 1.2).abs() < 1e-6 && (g[1][3] - 1.0).abs() < 1e-6,
        "{g:?}"
    );
    for k in 0..NA {
        assert!(
            (g[0][NS + k] - 40.0).abs() < 1e-5 && (g[1][NS + k] - 30.0).abs() < 1e-5,
            "{g:?}"
        );
    }
    assert!(f.params.local.iter().all(|b| (b[0] - 3.0).abs() < 1e-6));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(6))]

    /// Random crossing pairs (1–5°, offsets ±1 px, noise sd 1): each line
    /// within 5 of its own sd (the fit's covariance, which at the optimum
    /// is the Cramér–Rao bound of the model) plus 0.005° / 0.01 px.
    #[test]
    fn recovers_random_crossing_pairs(
        deg in 1.0f64..5.0, dv in -1.0f64..1.0, slope in 3.0f64..12.0, seed in 0u64..1000,
    ) {
        let truth = [ridge(24.0, slope), ridge(24.0 + dv, slope + deg)];
        let img = image(&truth, 1.0, seed);
        let out = resolve_on(&img, &[frame_line(&truth[0]), frame_line(&truth[1])]);
        prop_assert_eq!(out.len(), 2);
        for r in &truth {
            let (x, (dt, _)) = out
                .iter()
                .map(|x| (x, error(&x.line.line, r)))
                .min_by(|a, b| a.1.0.abs().total_cmp(&b.1.0.abs()))
                .unwrap();
            let sd = x.cov[(0, 0)].sqrt().to_degrees();
            prop_assert!(dt.abs() < 5.0 * sd + 0.005, "dθ {dt}°, sd {sd}°");
        }
    }

    /// On a single noisy ridge the joint fit (K = 1) and the profile fit
    /// agree within a fifth of the line's sd (the two weigh the slices
    /// slightly differently) plus 1e-4°, on the same columns; where one
    /// kept a slice the other dropped (at most two), plus what each such
    /// slice can move the line ([`one_slice_sd`];
    /// `single_ridge_with_a_slice_kept_by_one_fit` is the case that needs
    /// it). Over 120 random cases the RMS of the difference is 0.05 sd;
    /// of 300 others, 7 have a column kept by one fit only and 2 of those
    /// fail the bound without its one-slice term, none with it.
    #[test]
    fn single_ridge_matches_profile_fit(
        v0 in 20.0f64..28.0, slope in -20.0f64..20.0, seed in 0u64..1000,
    ) {
        let d = single_ridge_difference(v0, slope, seed);
        prop_assert!(d.differ <= 2, "{} columns kept by one fit only", d.differ);
        prop_assert!(d.dt.abs() < d.tol, "{:?}", d);
    }
}

/// The joint fit (K = 1) against the profile fit on one noisy ridge:
/// their θ difference, its tolerance and how many columns one kept alone.
#[derive(Debug)]
struct SingleRidge {
    dt: f64,
    sd: f64,
    tol: f64,
    differ: usize,
}

fn single_ridge_difference(v0: f64, slope: f64, seed: u64) -> SingleRidge {
    let r = ridge(v0, slope);
    let img = image(&[r], 1.0, seed);
    let seed_line = seeded(frame_line(&r), (2.0, W as f64 - 3.0));
    let (single, pts, _) = profiled(&img, &seed_line);
    let out = resolve_on(&img, &[seed_line.line]);
    assert_eq!(out.len(), 1);
    let sd = out[0].cov[(0, 0)].sqrt().to_degrees();
    let dt = (out[0].line.line.theta_t - single.theta_t).to_degrees();
    // The columns each fit kept: their bad-fit tests differ (the whole
    // slice's residual against the ridge's neighbourhood's), so now and
    // then one drops a noisy slice the other keeps.
    let (a, b) = (kept_columns(&pts), kept_columns(&out[0].samples));
    let differ = a.symmetric_difference(&b).count();
    let tol = (0.2 + differ as f64 * one_slice_sd(a.len())) * sd + 1e-4;
    SingleRidge {
        dt,
        sd,
        tol,
        differ,
    }
}

/// The case that failed the bound without its one-slice term: the joint
/// fit drops column 149, whose profile centre is 0.051 px off, and the
/// lines differ by 0.35 of their sd.
#[test]
fn single_ridge_with_a_slice_kept_by_one_fit() {
    let d = single_ridge_difference(24.35, 10.59, 632);
    assert_eq!(d.differ, 1, "{d:?}");
    assert!(
        d.dt.abs() > 0.2 * d.sd + 1e-4 && d.dt.abs() < d.tol,
        "{d:?}"
    );
}

/// The profile fit of `seed` alone on `img` (no neighbours, no partner);
/// the test fails when it fits none.
fn profiled(img: &GrayImage, seed: &FittedLine) -> (PolarLine, Vec<FramePoint>, RidgeShape) {
    profile_line(img, &pixels(), &frame(), seed, &Neighbours::default(), None).unwrap()
}

/// The image columns of a line's samples, rounded.
fn kept_columns(samples: &[FramePoint]) -> std::collections::BTreeSet<i64> {
    samples
        .iter()
        .map(|p| frame().to_ideal(p.pos).0.x.round() as i64)
        .collect()
}

/// How far one slice that one fit keeps and the other drops can move a
/// line, in the line's θ sd: a centre 4 of its sd off (the most the
/// profile's outlier test keeps) at the end of n evenly spread, evenly
/// weighted slices moves the slope by 4 x w / Σ w x² with x = L / 2 and
/// Σ w x² = n w L² / 12, i.e. by 4 √(3 / n) of its sd.
fn one_slice_sd(n: usize) -> f64 {
    4.0 * (3.0 / n as f64).sqrt()
}

/// The image columns a resolved line's samples span.
fn columns(r: &Resolved) -> (f64, f64) {
    let u = r.samples.iter().map(|p| frame().to_ideal(p.pos).0.x);
    (
        u.clone().fold(f64::INFINITY, f64::min),
        u.fold(f64::NEG_INFINITY, f64::max),
    )
}

/// Three near-collinear ridges 1.5 px apart (1.4 widths: their sum has a
/// single flat top), seeded by two lines as the extraction finds them
/// (one on a blend of two): K = 3, each ridge within 0.01 px and 0.005°
/// noise-free; with noise of sd 0.3, K = 3 and each within 4 of its own
/// sd plus 0.005° / 0.01 px.
#[test]
fn three_ridges_one_and_a_half_px_apart() {
    let truth = [ridge(22.5, 8.0), ridge(24.0, 8.2), ridge(25.5, 7.9)];
    let seeds = [
        frame_line(&Ridge {
            v0: 23.2,
            ..truth[0]
        }),
        frame_line(&Ridge {
            v0: 24.9,
            ..truth[2]
        }),
    ];
    for (noise, sds) in [(0.0, 0.0), (0.3, 4.0)] {
        let img = image(&truth, noise, 7);
        let out = resolve_on(&img, &seeds);
        assert_eq!(out.len(), 3, "noise {noise}: {} lines", out.len());
        for r in &truth {
            let (x, (dt, dr)) = out
                .iter()
                .map(|x| (x, error(&x.line.line, r)))
                .min_by(|a, b| a.1.1.abs().total_cmp(&b.1.1.abs()))
                .unwrap();
            let (st, sr) = (x.cov[(0, 0)].sqrt().to_degrees(), x.cov[(1, 1)].sqrt());
            assert!(
                dt.abs() < sds * st + 0.005 && dr.abs() < sds * sr + 0.01,
                "noise {noise}: dθ {dt}° (sd {st}), dρ {dr} px (sd {sr})"
            );
        }
    }
}

/// One line whose brightness halves at column 79.5 (two collinear
/// streaks end to end, amplitudes 50 and 25, noise sd 1): split in two at
/// the step (the samples of one end, of the other begin, within 3
/// columns of it), each on the line within 4 of its sd plus 0.005°.
#[test]
fn brightness_step_splits_the_ridge() {
    let r = ridge(23.4, 9.0);
    let truth = [
        Ridge {
            u: (0.0, 79.5),
            ..r
        },
        Ridge {
            a: 25.0,
            u: (79.5, W as f64),
            ..r
        },
    ];
    let img = image(&truth, 1.0, 3);
    let out = resolve_on(&img, &[frame_line(&Ridge { v0: 23.6, ..r })]);
    assert_eq!(out.len(), 2, "{} lines", out.len());
    let mut cols: Vec<(f64, f64)> = out.iter().map(columns).collect();
    cols.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert!(
        (cols[0].1 - 79.5).abs() <= 3.0 && (cols[1].0 - 79.5).abs() <= 3.0,
        "{cols:?}"
    );
    for x in &out {
        let (dt, _) = error(&x.line.line, &r);
        let sd = x.cov[(0, 0)].sqrt().to_degrees();
        assert!(dt.abs() < 4.0 * sd + 0.005, "dθ {dt}°, sd {sd}°");
    }
}

/// Two streaks leaving one place nearly together (two granules of one
/// vane side by side: `gap` px apart at column 0, parting at `deg`) beside
/// a third `c_gap` px off, crossing at 1°, seeded as the extraction finds
/// them: the third alone, one line on the blend (between the two at the
/// start, on the second at the end) and a fragment of the first where the
/// two have parted (columns 90 on). All three are recovered within
/// 0.02° and 0.02 px (noise sd 1, amplitudes 50 and 40). Before the
/// candidates that carry a ridge over its bundle and part one from an
/// end, and before a ridge that went dark was dropped rather than the
/// set, the fit stopped at three ridges 0.14–0.42° and 0.08–1.26 px off in
/// these cases.
#[test]
fn a_parting_pair_beside_a_third_ridge() {
    for (sigma, gap, deg, c_gap) in [
        (1.65, 2.0, 1.0, 6.0),
        (1.1, 1.5, 1.4, 4.5),
        (1.1, 1.2, 1.0, 4.0),
    ] {
        let a = ridge(22.0, 8.0);
        let m = (8.0f64 + deg).to_radians().tan();
        let b = Ridge {
            v0: a.v0 - 80.0 * a.m + gap + 80.0 * m,
            m,
            ..a
        };
        let c = Ridge {
            v0: a.v0 - c_gap,
            m: 7f64.to_radians().tan(),
            a: 40.0,
            ..a
        };
        let truth = [a, b, c];
        let img = image_sigma(&truth, sigma, 1.0, 5);
        let start = 0.5 * (a.v0 + b.v0 - 78.0 * (a.m + b.m));
        let end = b.v0 + 77.0 * b.m;
        let blend = Ridge {
            v0: 0.5 * (start + end),
            m: (end - start) / 155.0,
            ..a
        };
        let last = W as f64 - 3.0;
        let lines = [
            seeded(frame_line(&c), (2.0, last)),
            seeded(frame_line(&blend), (2.0, last)),
            seeded(
                frame_line(&Ridge {
                    v0: a.v0 - 0.2,
                    ..a
                }),
                (90.0, last),
            ),
        ];
        let (px, f, outside) = (pixels(), frame(), Neighbours::default());
        let cut = Cut {
            image: &img,
            px: &px,
            frame: &f,
            by_column: true,
            outside: &outside,
        };
        let out = resolve(&cut, &lines, &[0, 1, 2], &[]).expect("resolved");
        assert_eq!(out.len(), 3, "σ {sigma}, gap {gap}: {} lines", out.len());
        for (dt, dr) in matched(&out, &truth) {
            assert!(
                dt.abs() < 0.02 && dr.abs() < 0.02,
                "σ {sigma}, gap {gap}: dθ {dt}°, dρ {dr} px"
            );
        }
    }
}
