//! Known answers on tiny literal images (the profile tests' own ridges):
//! two ridges inside one seed's window are two lines, one ridge is none,
//! and two ridges crossing inside the line keep their own sides.

use super::*;
use crate::stages::PolarLine;
use crate::stages::profile::tests::{
    H, W, frame, frame_line, gaussian_noise, image_of_width, pixels, seeded,
};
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
