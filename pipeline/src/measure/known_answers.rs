//! Known-answer tests on tiny literal images (48 × 48 px), in the style of
//! imageproc's Hough tests: lines at known positions relative to A_i, whose
//! ρ, θ_T and θ_out (eq. 10) are worked out by hand below, through the
//! whole measurement with a small rig (no distortion, flat disc, so
//! θ_out = θ_out_im and the ideal pixels are the raw ones).
//!
//! Frame (docs/model.md §1, ccw disc): x = u − A.u, y = A.v − v. A line
//! (θ_T, ρ) is x cos θ_T + y sin θ_T = ρ, granules moving along
//! d = (−sin θ_T, cos θ_T), λ = p·d > 0.
//!
//! Why the answers are exact, and the tolerances: every line is drawn with
//! a Gaussian profile about a line through pixel centres, on a flat
//! background, and the (replicate-extended) image is mirror-symmetric about
//! that line; so are the filter's responses, the strength, and the parabola
//! of the sub-pixel ridge, whose offset is 0 up to the `f32` rounding of
//! the filter (~1e-6 relative, a few 1e-6 px). Every ridge position then
//! lies on the line to ~1e-5 px, and the principal axis of collinear points
//! is the line itself: ρ to 1e-4 px and θ_T to 1e-4° are far above that
//! rounding and far below the Hough cell (0.5°, 1.5 px). θ_out = acos(ρ/r)
//! moves by dρ / (r sin θ_out) ≈ 1e-4 / 35 rad, under 1e-3°.

use super::tests::small_rig;
use super::*;
use crate::output::Trajectory;
use crate::synth;
use model::frame::Sense;

/// The known-answer tests' options: the default ones with a shorter
/// minimum segment, as a 48 px image holds at most 42 examined pixels of a
/// line (3 px from each border are not examined), and a peak threshold of
/// μ + 1·√μ: the default μ + 5√μ assumes a background of scattered votes,
/// but here every vote is a line's own, so μ is already a good part of a
/// line's count (20 pixels voting in ~20 columns each: μ ≈ 12.5, and
/// 12.5 + 5√12.5 ≈ 30 > 20).
fn opts() -> MeasureOptions {
    MeasureOptions {
        min_segment_px: 16,
        peak_k: 1.0,
        // The lines of these 48 px images are too short for the profile
        // fit (fewer than MIN_SLICES slices) and so `ambiguous`: kept, the
        // geometry is what is tested.
        keep_ambiguous: true,
        ..MeasureOptions::default()
    }
}

/// A 48 × 48 image, flat at 10, with bright lines (σ = 1 px, amplitude 50)
/// along the given segments (drawn past the image: no end caps inside it).
fn image(segments: &[([f64; 2], [f64; 2])]) -> GrayImage {
    let mut img = GrayImage::filled(48, 48, 10.0);
    for &(p0, p1) in segments {
        synth::draw_line(&mut img, p0, p1, 1.0, 50.0);
    }
    img
}

/// The rig: A at `center` (raw = ideal pixels), vane radius `r` px, ring
/// from `inner` px (300 px wide).
fn rig(center: [f64; 2], r: f64, inner: f64) -> Rig {
    let mut rig = small_rig(48, 48, center, r, 0.0, Sense::Ccw);
    rig.measurement.ring_inner_px = Some(inner);
    rig.validate().unwrap();
    rig
}

fn assert_line(t: &Trajectory, theta_t_deg: f64, rho: f64, theta_out_deg: f64) {
    assert!(
        (t.theta_t_deg - theta_t_deg).abs() < 1e-4,
        "θ_T {} vs {theta_t_deg}",
        t.theta_t_deg
    );
    assert!((t.rho_px - rho).abs() < 1e-4, "ρ {} vs {rho}", t.rho_px);
    assert!(
        (t.theta_out_im_deg - theta_out_deg).abs() < 1e-3,
        "θ_out_im {} vs {theta_out_deg}",
        t.theta_out_im_deg
    );
    // A flat disc seen straight down: eq. 18 changes nothing.
    assert!((t.theta_out_deg - t.theta_out_im_deg).abs() < 1e-12);
}

/// (a) One horizontal line, row v = 24, with A = (70, 44), r_vane = 40 px.
/// Every pixel has y = 44 − 24 = 20, so the line is y = 20: θ_T = 90°,
/// ρ = 20, moving along d = (−1, 0) (λ = 70 − u > 0 for every u < 70).
/// eq. 10: θ_out = acos(20 / 40) = 60°; eq. 11: θ_vane = 90° + 60° = 150°;
/// E = ρ n + r sin θ_out d = (−20√3, 20), i.e. u = 70 − 20√3, v = 24.
/// The examined pixels are u = 3..=44 (3 px from the borders), all in the
/// ring (r from √(26² + 20²) ≈ 32.8 to √(67² + 20²) ≈ 69.9 ≥ 25): 42 of
/// them, the segment from λ = 26 (u = 44) to λ = 67 (u = 3).
#[test]
fn one_horizontal_line() {
    let img = image(&[([-20.0, 24.0], [67.0, 24.0])]);
    let m = measure(&img, &rig([70.0, 44.0], 40.0, 25.0), &opts()).unwrap();
    assert_eq!(m.trajectories.len(), 1, "{:?}", m.trajectories);
    let t = &m.trajectories[0];
    assert_line(t, 90.0, 20.0, 60.0);
    assert!(
        (t.theta_vane_deg - 150.0).abs() < 1e-3,
        "{}",
        t.theta_vane_deg
    );
    let e = t.ejection_point_ideal_px;
    assert!((e[0] - (70.0 - 20.0 * 3f64.sqrt())).abs() < 1e-3 && (e[1] - 24.0).abs() < 1e-3);
    assert_eq!(t.pixels, 42);
    let [s0, s1] = t.segment_ideal_px;
    assert!(
        (s0[0] - 44.0).abs() < 1e-3 && (s0[1] - 24.0).abs() < 1e-3,
        "{s0:?}"
    );
    assert!(
        (s1[0] - 3.0).abs() < 1e-3 && (s1[1] - 24.0).abs() < 1e-3,
        "{s1:?}"
    );
    // Hough only: every θ column within δ of 90° with 41 px · sin δ ≤ 1.5 px
    // (the pixels' ρ spread fits one ρ cell: δ ≤ 2.1°) can hold all 42
    // votes, and ties go to the lower cell, so the cell's θ_T is within
    // 2.1° plus half a cell (0.25°) of 90°; its ρ is within half a ρ cell
    // (0.75 px) of the pixels' ρ at that θ_T, which differs from 20 by at
    // most 67 px · sin 2.35° ≈ 2.75 px.
    let hough = MeasureOptions {
        refine: false,
        ..opts()
    };
    let m = measure(&img, &rig([70.0, 44.0], 40.0, 25.0), &hough).unwrap();
    assert_eq!(m.trajectories.len(), 1);
    let t = &m.trajectories[0];
    assert!((t.theta_t_deg - 90.0).abs() <= 2.35, "{}", t.theta_t_deg);
    assert!((t.rho_px - 20.0).abs() <= 0.75 + 2.75, "{}", t.rho_px);
}

/// (b) Two crossing lines: the horizontal row v = 10 and the anti-diagonal
/// u + v = 47 (the image's own diagonal, so the image is symmetric about
/// it), crossing at (37, 10). With k = 79, A = (47 + k − (10 + k/√6),
/// 10 + k/√6) and r_vane = 2k/√6 ≈ 64.5 px:
/// - the row has y = A.v − 10 = k/√6: θ_T = 90°, ρ = k/√6 = r/2, so
///   θ_out = acos(1/2) = 60°;
/// - on the diagonal −x + y = A.u + A.v − (u + v) = k, so with
///   n = (−1, 1)/√2: θ_T = 135°, ρ = k/√2 = r √3/2, θ_out = acos(√3/2) = 30°;
///   it moves along d = (−1, −1)/√2 (λ > 0 for u − v < A.u − A.v ≈ 41.5).
///
/// Near the crossing each line's ridge is disturbed by the other, within
/// the filter's reach (e^{−α n}, α = 0.75: ~5 px for 2 %): of ~40 members,
/// at most ~10 lie there, each off by at most the half-pixel clamp of the
/// sub-pixel fit, so ρ may move by up to 10 · 0.5 / 40 ≈ 0.1 px and θ_T by
/// about that over the segment's half-length (0.1 / 20 rad ≈ 0.3°): these
/// bounds, not the exact ones of (a), are what this case asserts.
#[test]
fn two_crossing_lines() {
    let k = 79.0;
    let s6 = 6f64.sqrt();
    let a = [47.0 + k - (10.0 + k / s6), 10.0 + k / s6];
    let r = 2.0 * k / s6;
    let img = image(&[
        ([-20.0, 10.0], [67.0, 10.0]),
        ([-10.0, 57.0], [57.0, -10.0]),
    ]);
    let m = measure(&img, &rig(a, r, 45.0), &opts()).unwrap();
    assert_eq!(m.trajectories.len(), 2, "{:?}", m.trajectories);
    let by_angle = |want: f64| {
        m.trajectories
            .iter()
            .find(|t| (t.theta_t_deg - want).abs() < 1.0)
            .unwrap_or_else(|| panic!("no line at θ_T ≈ {want}°: {:?}", m.trajectories))
    };
    for (t, theta_t, rho, theta_out) in [
        (by_angle(90.0), 90.0, k / s6, 60.0),
        (by_angle(135.0), 135.0, k / 2f64.sqrt(), 30.0),
    ] {
        eprintln!(
            "θ_T {} (want {theta_t}), ρ {} (want {rho}), θ_out {} (want {theta_out})",
            t.theta_t_deg, t.rho_px, t.theta_out_im_deg
        );
        assert!(
            (t.theta_t_deg - theta_t).abs() < 0.3,
            "θ_T {}",
            t.theta_t_deg
        );
        assert!((t.rho_px - rho).abs() < 0.1, "ρ {} vs {rho}", t.rho_px);
        // dθ_out = dρ / (r sin θ_out) ≤ 0.1 / (64.5 · 0.5) rad ≈ 0.18°.
        assert!(
            (t.theta_out_im_deg - theta_out).abs() < 0.18,
            "θ_out {}",
            t.theta_out_im_deg
        );
    }
}

/// (c) A line cut by the ring's inner edge: case (a)'s line with the ring
/// from 51.5 px. A pixel at λ = 70 − u is at radius √(λ² + 20²), inside
/// the ring for λ ≥ √(51.5² − 20²) ≈ 47.46, i.e. u ≤ 22 (λ = 48,
/// radius 52): the exact ring test keeps u = 3..=22, 20 pixels, and the
/// line is still θ_T = 90°, ρ = 20, θ_out = 60°, its segment starting at the
/// ring's edge, (22, 24), and ending at (3, 24).
#[test]
fn line_cut_by_the_ring_edge() {
    let img = image(&[([-20.0, 24.0], [67.0, 24.0])]);
    let m = measure(&img, &rig([70.0, 44.0], 40.0, 51.5), &opts()).unwrap();
    assert_eq!(m.trajectories.len(), 1, "{:?}", m.summary.detection);
    let t = &m.trajectories[0];
    assert_line(t, 90.0, 20.0, 60.0);
    assert_eq!(t.pixels, 20);
    // 20 px: too short for the profile fit's 20 slices after its end trim.
    assert_eq!(t.quality, crate::Quality::Ambiguous);
    let ok_only = MeasureOptions {
        keep_ambiguous: false,
        ..opts()
    };
    let m2 = measure(&img, &rig([70.0, 44.0], 40.0, 51.5), &ok_only).unwrap();
    assert!(m2.trajectories.is_empty());
    assert_eq!((m2.summary.count, m2.summary.ambiguous), (0, 1));
    let [s0, s1] = t.segment_ideal_px;
    assert!(
        (s0[0] - 22.0).abs() < 1e-3 && (s0[1] - 24.0).abs() < 1e-3,
        "{s0:?}"
    );
    assert!(
        (s1[0] - 3.0).abs() < 1e-3 && (s1[1] - 24.0).abs() < 1e-3,
        "{s1:?}"
    );
    assert_eq!(m.summary.detection.ring_line_pixels, 20);
}
