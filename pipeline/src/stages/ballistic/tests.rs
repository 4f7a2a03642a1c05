//! The correction against exact projections of drag-free flights, drawn by
//! the test's own closed-form parabola and pinhole (not `model::flight` nor
//! `Camera`): corrected, the principal-axis line gives the true θ_out and
//! θ_vane to 1e-6°; uncorrected, it misses by gravity's bias. A flight
//! with drag, drawn by the test's own integrator, is recovered when the
//! rig names its granule.

use super::*;
use model::frame::Sense;
use model::kinematics::{VaneGeometry, outlet_from_relative_speed};
use model::rig::EXAMPLE_RIG;
use nalgebra::Point2;
use proptest::prelude::*;

struct Case {
    cone_deg: f64,
    pitch_deg: f64,
    vane_deg: f64,
    u: f64,
    cam: [f64; 2],
    height: f64,
    sense: Sense,
}

/// `(rig, members' frame points, true θ_out, true world θ_vane)`; `None`
/// when fewer than 50 samples fall in the image.
fn draw(c: &Case) -> Option<(Rig, Vec<FramePoint>, f64, f64)> {
    draw_with_drag(c, 0.0)
}

/// The position at `t` of a flight from `p0` at `v0` under gravity and
/// drag `k` (1/m): the test's own RK4 in steps of at most 10 µs (a
/// hundredth of the correction's), for `k > 0`; the closed-form parabola
/// for `k = 0`.
fn position(p0: Point3<f64>, v0: Vector3<f64>, k: f64, t: f64) -> Point3<f64> {
    if k == 0.0 {
        return p0 + v0 * t - Vector3::z() * (0.5 * GRAVITY_M_S2 * t * t);
    }
    let acc = |v: &Vector3<f64>| -Vector3::z() * GRAVITY_M_S2 - k * v.norm() * v;
    let n = (t / 1e-5).ceil().max(1.0) as usize;
    let h = t / n as f64;
    let (mut p, mut v) = (p0, v0);
    for _ in 0..n {
        let (k1v, k1p) = (acc(&v), v);
        let (k2v, k2p) = (acc(&(v + 0.5 * h * k1v)), v + 0.5 * h * k1v);
        let (k3v, k3p) = (acc(&(v + 0.5 * h * k2v)), v + 0.5 * h * k2v);
        let (k4v, k4p) = (acc(&(v + h * k3v)), v + h * k3v);
        p += h / 6.0 * (k1p + 2.0 * k2p + 2.0 * k3p + k4p);
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    }
    p
}

/// [`draw`] of a flight with drag `k` (1/m).
fn draw_with_drag(c: &Case, drag: f64) -> Option<(Rig, Vec<FramePoint>, f64, f64)> {
    let mut rig = Rig::from_toml_str(EXAMPLE_RIG).unwrap();
    let (f, cx, cy) = (rig.camera.fx_px, rig.camera.cx_px, rig.camera.cy_px);
    let h = c.height;
    rig.camera.dist = [0.0; 5];
    rig.camera.height_above_ejection_plane_m = h;
    rig.disc.cone_angle_deg = c.cone_deg;
    rig.disc.vane_pitch_deg = c.pitch_deg;
    rig.disc.sense = c.sense;
    // The test's pinhole: straight down from (cam, h), u right = world x,
    // v down = world −y.
    let pix = |p: Point3<f64>| {
        Point2::new(
            cx + f * (p.x - c.cam[0]) / (h - p.z),
            cy - f * (p.y - c.cam[1]) / (h - p.z),
        )
    };
    let a = pix(Point3::origin());
    rig.disc.center_px = [a.x, a.y];
    rig.validate().ok()?;
    let geom = VaneGeometry {
        vane_radius_m: rig.disc.vane_radius_m,
        pitch_rad: c.pitch_deg.to_radians(),
        cone_rad: c.cone_deg.to_radians(),
    };
    let vel = outlet_from_relative_speed(&geom, rig.omega_rad_s(), c.u);
    let s = c.sense.sign();
    let th = c.vane_deg.to_radians();
    let e_r = Vector3::new(th.cos(), th.sin(), 0.0);
    let e_t = Vector3::new(-th.sin(), th.cos(), 0.0) * s;
    let v = e_r * vel.v_r + e_t * vel.v_t + Vector3::z() * vel.v_k;
    let r = rig.disc.vane_radius_m;
    let tip = Point3::new(r * th.cos(), r * th.sin(), 0.0);
    let to_frame = |q: Point2<f64>| DiscPoint(Point2::new(q.x - a.x, -s * (q.y - a.y)));
    // 400 samples uniform in time from 1.1 r_vane outwards (≈ 0.25 m), with
    // uneven weights.
    let t0 = 0.1 * r / vel.v_h();
    let pts: Vec<FramePoint> = (0..400)
        .map(|k| {
            let t = t0 + 0.25 / vel.v_h() * k as f64 / 400.0;
            let p = position(tip, v, drag, t);
            FramePoint {
                pos: to_frame(pix(p)),
                w: 1.0 + 0.5 * (k as f64 * 0.37).sin(),
                normal: None,
            }
        })
        .collect();
    Some((rig, pts, vel.theta_out(), c.vane_deg))
}

fn fitted(pts: &[FramePoint]) -> Option<FittedLine> {
    let members: Vec<usize> = (0..pts.len()).collect();
    let Refinement::Refined(line) = principal_axis(pts, &members) else {
        return None;
    };
    let lam: Vec<f64> = pts.iter().map(|p| line.line.along(p.pos)).collect();
    Some(FittedLine {
        line,
        members,
        lam_min: lam.iter().copied().fold(f64::INFINITY, f64::min),
        lam_max: lam.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        rms_px: 0.0,
    })
}

/// `(θ_out error, θ_vane error)` in degrees of the fitted line, and of the
/// corrected one.
fn errors(c: &Case) -> Option<([f64; 2], [f64; 2])> {
    let (rig, pts, theta_out, vane_deg) = draw(c)?;
    errors_of(rig, &pts, theta_out, vane_deg)
}

/// [`errors`] of drawn samples, measured with `rig`.
fn errors_of(
    rig: Rig,
    pts: &[FramePoint],
    theta_out: f64,
    vane_deg: f64,
) -> Option<([f64; 2], [f64; 2])> {
    let fit = fitted(pts)?;
    let lens = rig.lens();
    let frame = DiscFrame::new(lens.ideal_from_raw(rig.center_raw()), rig.disc.sense);
    let kin = Kinematics::new(&rig, frame, crate::stages::rectify::Plane::none());
    let b = Ballistic::new(&rig, kin);
    let err = |l: &PolarLine| -> Option<[f64; 2]> {
        let (to, tv) = b.outlet(l)?;
        let tv = frame.world_angle(tv).to_degrees();
        let dv = (tv - vane_deg + 540.0).rem_euclid(360.0) - 180.0;
        Some([(to - theta_out).to_degrees(), dv])
    };
    let corrected = b.correct(pts, &fit.line, &mut Vec::new());
    Some((err(&fit.line)?, err(&corrected)?))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    /// Exact on drag-free flights: the corrected θ_out and θ_vane equal the
    /// truth to 1e-6° over cones 0–25°, pitches ±15°, speeds, camera
    /// offsets, heights and both senses.
    #[test]
    fn exact_on_drag_free_flights(
        cone_deg in 0.0f64..25.0,
        pitch_deg in -15.0f64..15.0,
        vane_deg in 0.0f64..360.0,
        u in 8.0f64..50.0,
        cam_x in -0.4f64..0.4,
        cam_y in -0.4f64..0.4,
        height in 0.8f64..1.5,
        cw in proptest::bool::ANY,
    ) {
        let sense = if cw { Sense::Cw } else { Sense::Ccw };
        let c = Case { cone_deg, pitch_deg, vane_deg, u, cam: [cam_x, cam_y], height, sense };
        let Some((_, [e_out, e_vane])) = errors(&c) else {
            prop_assume!(false);
            unreachable!();
        };
        prop_assert!(e_out.abs() < 1e-6, "θ_out off by {e_out:e}°");
        prop_assert!(e_vane.abs() < 1e-6, "θ_vane off by {e_vane:e}°");
    }
}

/// The paper's concave disc, a streak at 150° with the camera 0.4 m off it.
fn paper_case() -> Case {
    Case {
        cone_deg: 10.7,
        pitch_deg: -3.518,
        vane_deg: 150.0,
        u: 14.0,
        cam: [-0.2, -0.4],
        height: 1.0,
        sense: Sense::Ccw,
    }
}

/// The paper's concave disc with the camera 0.4 m off the streak: the
/// straight-line fit alone is off by gravity's bias (well over 0.01°),
/// which the correction removes.
#[test]
fn removes_a_visible_bias() {
    let c = paper_case();
    let (raw, corrected) = errors(&c).unwrap();
    eprintln!("uncorrected {raw:?}, corrected {corrected:?}");
    assert!(raw[0].abs() > 0.01, "{raw:?}");
    assert!(
        corrected[0].abs() < 1e-6 && corrected[1].abs() < 1e-6,
        "{corrected:?}"
    );
}

/// A KCl granule's path drawn with its drag (the test's own integrator):
/// a rig that names the granule flies it with the same drag and recovers
/// θ_out and θ_vane to 1e-7°; one that names none (a drag-free model)
/// misses by the drag's share of the bend.
#[test]
fn exact_on_a_flight_with_the_drag_the_rig_names() {
    let c = paper_case();
    let k = 3.0 * 1.2 * 0.5 / (4.0 * 1990.0 * 3e-3);
    let (rig, pts, theta_out, vane_deg) = draw_with_drag(&c, k).unwrap();
    let (_, blind) = errors_of(rig, &pts, theta_out, vane_deg).unwrap();
    let mut named = rig;
    named.measurement.granule = Some(model::material::MaterialPreset::Kcl);
    assert!((named.drag_k_per_m() - k).abs() < 1e-15);
    let (_, corrected) = errors_of(named, &pts, theta_out, vane_deg).unwrap();
    eprintln!("drag-free model {blind:?}, with the drag {corrected:?}");
    assert!(blind[0].abs() > 2e-4, "{blind:?}");
    assert!(
        corrected[0].abs() < 1e-7 && corrected[1].abs() < 1e-7,
        "{corrected:?}"
    );
}

#[test]
fn interpolation_is_exact_on_cubics() {
    let x = [0.0, 1.0, 2.5, 3.0, 4.0, 6.0];
    let f = |t: f64| 1.0 - 2.0 * t + 0.5 * t * t - 0.1 * t * t * t;
    let y: Vec<f64> = x.iter().map(|&t| f(t)).collect();
    for at in [0.0, 0.3, 1.7, 2.9, 5.5, 6.0] {
        assert!((interpolate(&x, &y, at).unwrap() - f(at)).abs() < 1e-12);
    }
    assert_eq!(interpolate(&x, &y, -0.1), None);
    assert_eq!(interpolate(&x, &y, 6.1), None);
}

#[test]
fn line_through_two_points() {
    // From (10, 0) to (10, 5): moving along +y, d = (0, 1) ⇒ θ_T = 0, ρ = 10.
    let l = line_through(
        DiscPoint(Point2::new(10.0, 0.0)),
        DiscPoint(Point2::new(10.0, 5.0)),
    )
    .unwrap();
    assert!(
        l.theta_t.abs() < 1e-15 && (l.rho() - 10.0).abs() < 1e-12,
        "{l:?}"
    );
    assert!((wrap_pi(2.5 * std::f64::consts::PI) - 0.5 * std::f64::consts::PI).abs() < 1e-12);
    assert!((wrap_pi(-1.5 * std::f64::consts::PI) - 0.5 * std::f64::consts::PI).abs() < 1e-12);
}
