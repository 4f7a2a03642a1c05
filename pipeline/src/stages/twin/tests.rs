//! Known answers on tiny literal images (the profile tests' own ridges):
//! two ridges inside one seed's window are two lines, one ridge is none,
//! and two ridges crossing inside the line keep their own sides.

use super::*;
use crate::stages::PolarLine;
use crate::stages::profile::tests::{
    H, W, frame, frame_line, gaussian_noise, image_of_width, pixels, seeded,
};
use crate::stages::uncertainty::MAX_AMPLITUDE_STEP;
use model::camera::IdealPixel;

/// A ridge through (u0, v0) of slope `m`: the signed distance of (u, v)
/// from it.
fn ridge(u0: f64, v0: f64, m: f64) -> impl Fn(f64, f64) -> f64 {
    let c = 1.0 / (1.0 + m * m).sqrt();
    move |u, v| (v - v0 - m * (u - u0)) * c
}

/// The largest distance, raw pixels, of the image line through (u0, v0)
/// of slope `m` from `l` over the image's columns 4 and W − 5.
fn off_px(l: &PolarLine, u0: f64, v0: f64, m: f64) -> f64 {
    let f = frame();
    [4.0, W as f64 - 5.0]
        .iter()
        .map(|&u| {
            let p = f.from_ideal(IdealPixel(Point2::new(u, v0 + m * (u - u0))));
            l.line.distance(p).abs()
        })
        .fold(0.0, f64::max)
}

/// [`twin`] of the seed through (u0, v0) of slope `m` on `img`, with no
/// other lines near.
fn twin_of(img: &GrayImage, u0: f64, v0: f64, m: f64) -> Option<[LinePiece; 2]> {
    let (px, fr) = (pixels(), frame());
    let others = Neighbours::default();
    let cut = Cut {
        image: img,
        px: &px,
        frame: &fr,
        others: &others,
    };
    twin(&cut, &[], &seeded(frame_line(u0, v0, m)))
}

/// Two KCl-like ridges (σ = 1.1 px) 2.4 px apart and parting at 0.3°,
/// seeded by the line between them: two lines, each on its ridge to
/// 0.01 px at both ends of the image (noise-free, so the pairs' fits are
/// exact but for the tails the window cuts).
#[test]
fn two_ridges_in_one_window_are_two_lines() {
    let (u0, v0, m): (f64, f64, f64) = (48.0, 30.4, 0.04);
    let m2 = (m.atan() + 0.3f64.to_radians()).tan();
    let (a, b) = (ridge(u0, v0 - 1.2, m), ridge(u0, v0 + 1.2, m2));
    let img = image_of_width(&[&a, &b], 1.1);
    let [lo, hi] = twin_of(&img, u0, v0, m).expect("a twin");
    let offs = [
        off_px(&lo.0.line, u0, v0 - 1.2, m),
        off_px(&hi.0.line, u0, v0 + 1.2, m2),
    ];
    let crossed = [
        off_px(&lo.0.line, u0, v0 + 1.2, m2),
        off_px(&hi.0.line, u0, v0 - 1.2, m),
    ];
    assert!(offs.iter().all(|&d| d < 0.01), "{offs:?}");
    assert!(crossed.iter().all(|&d| d > 2.0), "{crossed:?}");
    assert!(lo.1.len() >= MIN_SLICES && hi.1.len() >= MIN_SLICES);
}

/// One ridge, clean or under noise of 2 % of its peak on ten seeds, holds
/// no twin: its pairs gain past [`MIN_GAIN`] in no more than a few slices.
#[test]
fn one_ridge_has_no_twin() {
    let (u0, v0, m): (f64, f64, f64) = (48.0, 30.4, 0.04);
    let r = ridge(u0, v0, m);
    let clean = image_of_width(&[&r], 1.1);
    assert!(twin_of(&clean, u0, v0, m).is_none());
    for seed in 0..10 {
        let mut img = clean.clone();
        let noise = gaussian_noise((W * H) as usize, 1.0, seed);
        img.data
            .iter_mut()
            .zip(noise)
            .for_each(|(p, n)| *p += n as f32);
        assert!(twin_of(&img, u0, v0, m).is_none(), "seed {seed}");
    }
}

/// Two ridges crossing at 4° in the middle of the image (3.1 px apart
/// at its ends): sorted by their place across the window their centres
/// would swap lines at the crossing; the swap puts each back on its own
/// ridge, to 0.01 px at both ends.
#[test]
fn crossing_twins_keep_their_sides() {
    let (u0, v0, m): (f64, f64, f64) = (48.0, 30.4, 0.04);
    let tilt = |deg: f64| (m.atan() + deg.to_radians()).tan();
    let (m1, m2) = (tilt(2.0), tilt(-2.0));
    let (a, b) = (ridge(u0, v0, m1), ridge(u0, v0, m2));
    let img = image_of_width(&[&a, &b], 1.1);
    let [p, q] = twin_of(&img, u0, v0, m).expect("a twin");
    let (dp, dq) = (
        off_px(&p.0.line, u0, v0, m1).min(off_px(&p.0.line, u0, v0, m2)),
        off_px(&q.0.line, u0, v0, m1).min(off_px(&q.0.line, u0, v0, m2)),
    );
    assert!(dp < 0.01 && dq < 0.01, "{dp} {dq}");
    // One line on each ridge, not both on one.
    let on_first = |l: &PolarLine| off_px(l, u0, v0, m1) < 0.01;
    assert_ne!(on_first(&p.0.line), on_first(&q.0.line));
}

/// Twin slices along the line `y = 0` of a frame (λ = x), both ridges at
/// the given amplitudes and widths.
fn slices(ridges: impl Fn(f64) -> [(f64, f64); 2]) -> Vec<TwinSlice> {
    (0..120)
        .map(|k| {
            let x = k as f64;
            let [r, s] = ridges(x).map(|(amplitude, width)| RidgeFit {
                offset: 10.0,
                amplitude,
                centre: 0.0,
                width,
                centre_var_unit: 1.0,
                ssr: 0.0,
            });
            TwinSlice {
                pos: [
                    DiscPoint(Point2::new(x, 0.0)),
                    DiscPoint(Point2::new(x, 2.5)),
                ],
                fit: [r, s],
                gain: 100.0,
            }
        })
        .collect()
}

/// The line `y = 0`, λ growing with x.
fn x_axis() -> FittedLine {
    let line = PolarLine::new(-std::f64::consts::FRAC_PI_2, 0.0);
    assert!((line.line.along(DiscPoint(Point2::new(7.0, 0.0))) - 7.0).abs() < 1e-12);
    seeded(line)
}

/// Where two ridges close, the pair fit shares their light between them
/// freely: light traded between the two (amplitude and width both,
/// their summed flux a·s constant) is no step of either, though each
/// ridge's own amplitude steps by a fifth.
#[test]
fn light_traded_between_twins_is_no_step() {
    let bump = |x: f64| if (50.0..70.0).contains(&x) { 10.0 } else { 0.0 };
    let found = slices(|x| {
        let a = 50.0 + bump(x);
        // Side 1 gives up the flux side 0 gains: (a·1.0) + (b·1.25) = 87.5.
        [(a, 1.0), ((87.5 - a) / 1.25, 1.25)]
    });
    let l = x_axis();
    let own: Vec<(f64, f64)> = found
        .iter()
        .map(|t| (t.pos[0].0.x, t.fit[0].amplitude))
        .collect();
    assert!(amplitude_step(own) > 0.1);
    for s in 0..2 {
        assert!(pair_step(&found, s, &l).abs() < 1e-9, "side {s}");
    }
}

/// A third streak joining side 0 halfway steps the pair's light by its
/// own: side 0's step is that of its own amplitude (side 1 constant, the
/// same residuals), side 1's the same light over its own flux (a median
/// of 20 against side 0's 75).
#[test]
fn a_streak_joining_a_twin_steps_both() {
    let found = slices(|x| {
        let a = if x < 60.0 { 60.0 } else { 75.0 };
        [(a, 1.0), (20.0, 1.0)]
    });
    let l = x_axis();
    let own: Vec<(f64, f64)> = found
        .iter()
        .map(|t| (t.pos[0].0.x, t.fit[0].amplitude))
        .collect();
    let alone = amplitude_step(own);
    assert!(alone > MAX_AMPLITUDE_STEP, "{alone}");
    let (s0, s1) = (pair_step(&found, 0, &l), pair_step(&found, 1, &l));
    assert!((s0 / alone - 1.0).abs() < 1e-9, "{s0} {alone}");
    // Side 0's median amplitude is 75 (60 of 120 slices at each, the
    // upper middle), side 1's 20.
    assert!((s1 / s0 - 75.0 / 20.0).abs() < 1e-9, "{s1} {s0}");
}
