//! Physics tests: closed forms, invariants and the outlet relations, each
//! written out here independently of the code under test.

use super::*;
use crate::scenario::{
    DiscConfig, ExposureConfig, FeedConfig, FlightConfig, GranuleConfig, Kind, MaterialPreset,
};
use nalgebra::{Point3, Vector3};
use proptest::prelude::*;

const G: f64 = 9.81;

fn rpm_to_omega(rpm: f64) -> f64 {
    rpm * TAU / 60.0
}

/// A scenario built in code: `(rpm, cone°, r_p, μ_v, μ_d)`.
fn scenario(rpm: f64, cone_deg: f64, offset: f64, mu_v: f64, mu_d: f64) -> Scenario {
    let mut granules = GranuleConfig::preset(MaterialPreset::Kcl);
    granules.friction_vane = Some(mu_v);
    granules.friction_disc = Some(mu_d);
    granules.friction_sd = Some(0.0);
    Scenario {
        kind: Kind::Exposure,
        seed: 11,
        disc: DiscConfig {
            speed_rpm: rpm,
            sense: model::frame::Sense::Ccw,
            cone_angle_deg: cone_deg,
            vane_count: 4,
            vane_offsets_deg: None,
            vane_radius_m: 0.391,
            inner_radius_m: 0.1,
            vane_offset_m: Some(offset),
            vane_pitch_deg: None,
            step_deg: 1.0,
        },
        granules,
        feed: FeedConfig {
            radius_min_m: 0.12,
            radius_max_m: 0.3,
            sector_start_deg: 100.0,
            sector_width_deg: 90.0,
            mass_flow_kg_per_s: 0.2,
        },
        exposure: ExposureConfig::default(),
        flight: FlightConfig::default(),
        camera: Default::default(),
        lighting: Default::default(),
        background: Default::default(),
        sensor: Default::default(),
        rope: None,
        impact_screen: None,
        field: None,
        trays: None,
        markers: None,
        measurement: Default::default(),
    }
}

fn vane_params(
    omega: f64,
    cone: f64,
    offset: f64,
    mu_v: f64,
    mu_d: f64,
    step_deg: f64,
) -> VaneParams {
    let r_tip: f64 = 0.391;
    VaneParams {
        omega,
        cone,
        offset,
        mu_vane: mu_v,
        mu_disc: mu_d,
        g: G,
        s_tip: (r_tip * r_tip - offset * offset).sqrt() / cone.cos(),
        step_s: step_deg.to_radians() / omega,
    }
}

fn window() -> TimeWindow {
    TimeWindow {
        start_s: 0.0,
        end_s: 0.035,
    }
}

#[test]
fn frictionless_radial_flat_vane_matches_cosh() {
    // ℓ(t) = r₀ cosh ωt, so u = ω √(r_vane² − r₀²) and the time to the tip is
    // acosh(r_vane / r₀) / ω.
    for (rpm, r0) in [(800.0, 0.12), (540.0, 0.2), (1000.0, 0.35)] {
        let omega = rpm_to_omega(rpm);
        let p = vane_params(omega, 0.0, 0.0, 0.0, 0.0, 1.0);
        let path = slide(&p, r0).expect("frictionless granules slide");
        let r_tip: f64 = 0.391;
        let u = omega * (r_tip * r_tip - r0 * r0).sqrt();
        let t = (r_tip / r0).acosh() / omega;
        let rel = (path.outlet_speed() - u).abs() / u;
        assert!(
            rel < 1e-6,
            "rpm {rpm} r0 {r0}: u {} vs {u} (rel {rel:e})",
            path.outlet_speed()
        );
        assert!(
            (path.duration_s() - t).abs() < 1e-9,
            "time {} vs {t}",
            path.duration_s()
        );
        // Between nodes the dense output follows cosh too.
        for k in 0..=200 {
            let tn = path.duration_s() * k as f64 / 200.0;
            let (s, v) = path.state_at(tn).unwrap();
            assert!((s - r0 * (omega * tn).cosh()).abs() < 1e-8);
            assert!((v - r0 * omega * (omega * tn).sinh()).abs() < 1e-5);
        }
        // The intermediate states follow cosh too.
        for (tn, s, v) in path.states() {
            assert!((s - r0 * (omega * tn).cosh()).abs() < 1e-8);
            assert!((v - r0 * omega * (omega * tn).sinh()).abs() < 1e-6);
        }
    }
}

/// The closed form of ℓ̈ + 2μ_v ω ℓ̇ − ω² ℓ = −μ_d g from rest at r₀:
/// returns (ℓ(t), ℓ̇(t)).
fn friction_closed_form(omega: f64, mu_v: f64, mu_d: f64, r0: f64, t: f64) -> (f64, f64) {
    let root = (mu_v * mu_v + 1.0).sqrt();
    let (l1, l2) = (omega * (-mu_v + root), omega * (-mu_v - root));
    let c = mu_d * G / (omega * omega);
    let a = -l2 * (r0 - c) / (l1 - l2);
    let b = l1 * (r0 - c) / (l1 - l2);
    (
        a * (l1 * t).exp() + b * (l2 * t).exp() + c,
        a * l1 * (l1 * t).exp() + b * l2 * (l2 * t).exp(),
    )
}

#[test]
fn friction_radial_flat_vane_matches_linear_ode() {
    let r_tip = 0.391;
    for (rpm, r0, mu_v, mu_d) in [
        (800.0, 0.15, 0.4, 0.4),
        (600.0, 0.25, 0.3, 0.5),
        (1000.0, 0.1, 0.6, 0.2),
    ] {
        let omega = rpm_to_omega(rpm);
        // Tip crossing from the closed form, by bisection (ℓ is increasing).
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if friction_closed_form(omega, mu_v, mu_d, r0, mid).0 < r_tip {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let (_, u) = friction_closed_form(omega, mu_v, mu_d, r0, hi);
        let p = vane_params(omega, 0.0, 0.0, mu_v, mu_d, 1.0);
        let path = slide(&p, r0).expect("slides");
        let rel = (path.outlet_speed() - u).abs() / u;
        assert!(rel < 1e-6, "u {} vs {u} (rel {rel:e})", path.outlet_speed());
        assert!((path.duration_s() - hi).abs() < 1e-9);
    }
}

#[test]
fn stuck_granules_are_counted_and_excluded() {
    // Flat radial vane: at rest the drive ω² r₀ must beat μ_d g. At 20 rpm
    // and r₀ ≤ 0.3 m with μ_d = 0.5, ω² r₀ ≤ 1.3 < 4.9: everything sticks.
    let s = scenario(20.0, 0.0, 0.0, 0.5, 0.5);
    let sim = simulate_count(&s, window(), 200).unwrap();
    assert_eq!(sim.stuck, 200);
    assert!(sim.granules.is_empty());
    let p = vane_params(rpm_to_omega(20.0), 0.0, 0.0, 0.5, 0.5, 0.5);
    assert_eq!(slide(&p, 0.2).unwrap_err(), vane::Stuck::AtRest);
}

#[test]
fn pickup_happens_in_the_feed_sector_at_the_feed_radius() {
    for sense in [model::frame::Sense::Ccw, model::frame::Sense::Cw] {
        let mut s = scenario(800.0, 10.7, -0.024, 0.4, 0.4);
        s.disc.sense = sense;
        s.feed.sector_start_deg = 30.0;
        s.feed.sector_width_deg = 40.0;
        let sim = simulate_count(&s, window(), 300).unwrap();
        assert!(sim.granules.len() > 250);
        for g in &sim.granules {
            let p = g.position_at(g.t_pickup_s).unwrap();
            let r = p.x.hypot(p.y);
            assert!(
                (0.12 - 1e-12..=0.3 + 1e-12).contains(&r),
                "pickup radius {r}"
            );
            let psi = p.y.atan2(p.x).to_degrees().rem_euclid(360.0);
            assert!(
                (30.0 - 1e-7..=70.0 + 1e-7).contains(&psi),
                "pickup angle {psi}"
            );
            assert!(g.t_pickup_s >= g.t_drop_s);
            // The wait is less than the largest gap between vanes.
            assert!(g.t_pickup_s - g.t_drop_s < 0.25 * TAU / s.omega_rad_s() + 1e-12);
            assert!(g.position_at(g.t_pickup_s - 1e-9).is_none());
            // The vane the granule sits on points where the code says: the
            // granule's horizontal position minus r_p t lies along h.
            let beta = vane_angle_rad(&s, g.vane, g.t_pickup_s);
            let rp = s.vane_offset_m();
            let (h, t) = match sense {
                model::frame::Sense::Ccw => (
                    Vector3::new(beta.cos(), beta.sin(), 0.0),
                    Vector3::new(-beta.sin(), beta.cos(), 0.0),
                ),
                // Mirrored: t = k × h of the mirror image, mirrored back.
                model::frame::Sense::Cw => (
                    Vector3::new(beta.cos(), beta.sin(), 0.0),
                    Vector3::new(beta.sin(), -beta.cos(), 0.0),
                ),
            };
            let ph = Vector3::new(p.x, p.y, 0.0) - rp * t;
            assert!(
                ph.dot(&h) > 0.0 && (ph - ph.dot(&h) * h).norm() < 1e-9,
                "{sense:?}"
            );
        }
    }
}

#[test]
fn clockwise_disc_is_the_mirror_image() {
    // A nearly zero-width sector fixes the drop angle, so a cw disc fed at
    // ψ and a ccw disc fed at −ψ with mirrored vane offsets make mirror-image
    // granules from the same random draws.
    let mut ccw = scenario(800.0, 10.7, -0.024, 0.4, 0.4);
    ccw.feed.sector_width_deg = 1e-9;
    let mut cw = ccw.clone();
    cw.disc.sense = model::frame::Sense::Cw;
    cw.feed.sector_start_deg = 250.0;
    ccw.feed.sector_start_deg = 110.0 - 1e-9;
    cw.disc.vane_offsets_deg = Some(vec![10.0, 100.0, 190.0, 280.0]);
    ccw.disc.vane_offsets_deg = Some(vec![350.0, 260.0, 170.0, 80.0]);
    let a = simulate_count(&ccw, window(), 50).unwrap();
    let b = simulate_count(&cw, window(), 50).unwrap();
    assert_eq!(a.granules.len(), b.granules.len());
    for (ga, gb) in a.granules.iter().zip(&b.granules) {
        assert!((ga.truth.speed - gb.truth.speed).abs() < 1e-9);
        assert!((ga.truth.theta_out_deg - gb.truth.theta_out_deg).abs() < 1e-7);
        let d = (ga.truth.theta_vane_deg + gb.truth.theta_vane_deg).rem_euclid(360.0);
        assert!(
            d.min(360.0 - d) < 1e-6,
            "θ_vane {} vs {}",
            ga.truth.theta_vane_deg,
            gb.truth.theta_vane_deg
        );
        for k in 0..20 {
            assert!((ga.t_pickup_s - gb.t_pickup_s).abs() < 1e-9);
            let (t0, t1) = (
                ga.t_pickup_s.max(gb.t_pickup_s),
                ga.t_end_s().min(gb.t_end_s()),
            );
            let t = (t0 + (t1 - t0) * k as f64 / 19.0).min(t1);
            let (pa, pb) = (ga.position_at(t).unwrap(), gb.position_at(t).unwrap());
            assert!(
                (pa.x - pb.x).abs() < 1e-6
                    && (pa.y + pb.y).abs() < 1e-6
                    && (pa.z - pb.z).abs() < 1e-6
            );
            // Clockwise motion seen from above on the vane: (p × v)_z < 0.
            if t < gb.t_out_s {
                let vb = gb.velocity_at(t).unwrap();
                assert!(pb.x * vb.y - pb.y * vb.x < 0.0);
            }
        }
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let s = scenario(800.0, 10.7, -0.024, 0.4, 0.4);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| simulate(&s, window()).unwrap())
    };
    let one = run(1);
    let four = run(4);
    assert!(!one.granules.is_empty());
    assert_eq!(one, four);
}

#[test]
fn simulate_keeps_exactly_the_granules_that_reach_the_window() {
    let s = scenario(800.0, 10.7, -0.024, 0.4, 0.4);
    let w = window();
    let sim = simulate(&s, w).unwrap();
    assert!(sim.granules.len() > 50, "{}", sim.granules.len());
    assert!(sim.granules.iter().all(|g| g.overlaps(&w)));
    // Some are already in flight when the shutter opens, some are still on a
    // vane when it closes.
    assert!(sim.granules.iter().any(|g| g.t_out_s < w.start_s));
    assert!(sim.granules.iter().any(|g| g.t_out_s > w.end_s));
    // Drop order.
    assert!(
        sim.granules
            .windows(2)
            .all(|p| p[0].t_drop_s < p[1].t_drop_s && p[0].index < p[1].index)
    );
    // Completeness: a wider window's simulation, restricted to granules that
    // reach the narrow window, holds exactly the same granules (matched by
    // drop time, which is tied to the drop's slot and stream).
    let wide = simulate(
        &s,
        TimeWindow {
            start_s: -0.05,
            end_s: 0.08,
        },
    )
    .unwrap();
    let from_wide: Vec<&Granule> = wide.granules.iter().filter(|g| g.overlaps(&w)).collect();
    assert_eq!(from_wide.len(), sim.granules.len());
    for (a, b) in from_wide.iter().zip(&sim.granules) {
        assert_eq!(a.t_drop_s, b.t_drop_s);
        assert_eq!(a.truth, b.truth);
    }
    assert!(wide.granules.len() > sim.granules.len());
}

#[test]
fn dense_output_is_continuous_at_the_outlet() {
    let s = scenario(800.0, 10.7, 0.03, 0.4, 0.4);
    let sim = simulate_count(&s, window(), 40).unwrap();
    for g in &sim.granules {
        let e = g.truth.ejection_point_m;
        let pe = g.position_at(g.t_out_s).unwrap();
        assert!((pe - Point3::new(e[0], e[1], e[2])).norm() < 1e-12);
        let before = g.position_at(g.t_out_s - 1e-7).unwrap();
        let after = g.position_at(g.t_out_s + 1e-7).unwrap();
        let v = g.velocity_at(g.t_out_s).unwrap();
        assert!((after - before - 2e-7 * v).norm() < 1e-9);
        // E is at the tip radius in the ejection plane.
        assert!((e[0].hypot(e[1]) - 0.391).abs() < 1e-9 && e[2].abs() < 1e-9);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// docs/model.md §4's exact relations (the paper's eqs. 2–6), written out here,
    /// hold for every simulated outlet state; and the truth agrees with an
    /// independent world-frame outlet velocity ω k × E + u e.
    #[test]
    fn outlet_state_satisfies_the_outlet_relations(
        rpm in 300.0f64..1200.0,
        cone_deg in 0.0f64..30.0,
        offset in -0.08f64..0.08,
        mu_v in 0.0f64..0.6,
        mu_d in 0.0f64..0.6,
    ) {
        let s = scenario(rpm, cone_deg, offset, mu_v, mu_d);
        let sim = simulate_count(&s, window(), 6).unwrap();
        let omega = rpm_to_omega(rpm);
        let r_vane = 0.391;
        let tan_cone = cone_deg.to_radians().tan();
        let alpha = (offset / r_vane).asin();
        for g in &sim.granules {
            let t = &g.truth;
            let th = t.theta_out_deg.to_radians();
            let v_r = r_vane * omega * th.tan() / (1.0 + th.tan() * alpha.tan());
            prop_assert!((t.v_r - v_r).abs() < 1e-9 * v_r.abs().max(1.0), "v_r {} vs {v_r}", t.v_r);
            prop_assert!((t.v_t - v_r / th.tan()).abs() < 1e-9 * t.v_t.abs().max(1.0));
            let v_h = t.v_r.hypot(t.v_t);
            prop_assert!((v_h - v_r / th.sin()).abs() < 1e-9 * v_h);
            prop_assert!((t.v_k - v_r * tan_cone / alpha.cos()).abs() < 1e-9 * t.speed);
            let om = t.omega_out_deg.to_radians();
            prop_assert!((om.tan() - th.sin() * tan_cone / alpha.cos()).abs() < 1e-9);
            prop_assert!((t.speed - (t.v_r.powi(2) + t.v_t.powi(2) + t.v_k.powi(2)).sqrt()).abs() < 1e-9 * t.speed);

            // Independent world-frame outlet velocity from the disc's pose.
            let beta = vane_angle_rad(&s, g.vane, g.t_out_s);
            let (so, co) = cone_deg.to_radians().sin_cos();
            let e_dir = Vector3::new(co * beta.cos(), co * beta.sin(), so);
            let ep = Vector3::from(t.ejection_point_m);
            let u = g.vane_path().outlet_speed();
            let v_world = omega * Vector3::new(-ep.y, ep.x, 0.0) + u * e_dir;
            let v0 = g.flight().velocity_at(g.t_out_s).unwrap();
            prop_assert!((v_world - v0).norm() < 1e-9 * v0.norm(), "{v_world} vs {v0}");
            let theta_vane = ep.y.atan2(ep.x).to_degrees().rem_euclid(360.0);
            prop_assert!((theta_vane - t.theta_vane_deg).abs() < 1e-9);
        }
    }

    /// Without friction the rotating-frame energy ½ṡ² − ½ω²r² + g z is
    /// conserved along the vane.
    #[test]
    fn frictionless_energy_is_conserved(
        rpm in 300.0f64..1200.0,
        cone_deg in 0.0f64..35.0,
        offset in -0.09f64..0.09,
        r0 in 0.1f64..0.35,
    ) {
        let omega = rpm_to_omega(rpm);
        let cone = cone_deg.to_radians();
        let p = vane_params(omega, cone, offset, 0.0, 0.0, 1.0);
        let ell0 = (r0 * r0 - offset * offset).sqrt();
        let Ok(path) = slide(&p, ell0 / cone.cos()) else {
            // Slow, steep discs may not get going: then the drive at rest is
            // indeed not positive.
            prop_assert!(omega * omega * ell0 * cone.cos() <= G * cone.sin());
            return Ok(());
        };
        let energy = |s: f64, v: f64| {
            let ell = s * cone.cos();
            0.5 * v * v - 0.5 * omega * omega * (ell * ell + offset * offset) + G * (s - p.s_tip) * cone.sin()
        };
        let (_, s0, v0) = path.states().next().unwrap();
        let e0 = energy(s0, v0);
        let scale = 0.5 * omega * omega * 0.391 * 0.391;
        for (_, s, v) in path.states() {
            prop_assert!((energy(s, v) - e0).abs() < 1e-9 * scale, "{} vs {e0}", energy(s, v));
        }
    }

    /// Halving the step changes the outlet speed by less than 1e-6 relative,
    /// with friction and either pitch (a backward pitch has the |N_v| kink).
    #[test]
    fn halving_the_step_barely_changes_the_outlet_speed(
        rpm in 300.0f64..1200.0,
        cone_deg in 0.0f64..30.0,
        offset in -0.09f64..0.09,
        mu_v in 0.0f64..0.7,
        mu_d in 0.0f64..0.7,
        r0 in 0.1f64..0.35,
    ) {
        let omega = rpm_to_omega(rpm);
        let cone = cone_deg.to_radians();
        let ell0 = (r0 * r0 - offset * offset).sqrt();
        // The default step (1° of disc rotation) against half of it.
        let a = slide(&vane_params(omega, cone, offset, mu_v, mu_d, 1.0), ell0 / cone.cos());
        let b = slide(&vane_params(omega, cone, offset, mu_v, mu_d, 0.5), ell0 / cone.cos());
        match (a, b) {
            (Ok(a), Ok(b)) => {
                let rel = (a.outlet_speed() - b.outlet_speed()).abs() / b.outlet_speed();
                prop_assert!(rel < 1e-6, "rel {rel:e}");
                prop_assert!(a.outlet_s() == b.outlet_s());
            }
            (Err(x), Err(y)) => prop_assert_eq!(x, y),
            (a, b) => prop_assert!(false, "step changed the outcome: {:?} vs {:?}", a.is_ok(), b.is_ok()),
        }
    }

    /// In still air drag lies along v and gravity is vertical, so the
    /// horizontal projection of every flight path is a straight line.
    #[test]
    fn flight_paths_are_straight_seen_from_above(
        rpm in 300.0f64..1200.0,
        cone_deg in 0.0f64..30.0,
        offset in -0.08f64..0.08,
    ) {
        let s = scenario(rpm, cone_deg, offset, 0.4, 0.4);
        let sim = simulate_count(&s, window(), 6).unwrap();
        for g in &sim.granules {
            let f = g.flight();
            let p0 = f.position_at(f.t_start_s()).unwrap();
            let v0 = f.velocity_at(f.t_start_s()).unwrap();
            let dir = Vector3::new(v0.x, v0.y, 0.0).normalize();
            for k in 0..=50 {
                let t = (f.t_start_s() + (f.t_end_s() - f.t_start_s()) * k as f64 / 50.0).min(f.t_end_s());
                let d = f.position_at(t).unwrap() - p0;
                let off = d.x * dir.y - d.y * dir.x;
                prop_assert!(off.abs() < 1e-9, "off-line by {off:e} m");
            }
            // And the flight ends on the followed radius.
            let e = f.end_point();
            prop_assert!((e.x.hypot(e.y) - 1.5).abs() < 1e-9);
        }
    }
}

#[test]
fn absurd_mass_flow_is_an_error_not_an_exhausted_memory() {
    let mut s = scenario(800.0, 10.7, -0.024, 0.4, 0.4);
    s.granules.diameter_mean_mm = Some(0.3);
    s.granules.diameter_sd_mm = Some(0.0);
    s.feed.mass_flow_kg_per_s = 500.0;
    let err = simulate(&s, window()).unwrap_err().to_string();
    assert!(err.contains("feed.mass_flow_kg_per_s"), "{err}");
}

#[test]
fn a_bad_window_is_an_error() {
    let s = scenario(800.0, 10.7, -0.024, 0.4, 0.4);
    let w = TimeWindow {
        start_s: 1.0,
        end_s: 0.0,
    };
    assert!(simulate(&s, w).is_err());
    assert!(simulate_count(&s, w, 10).is_err());
}

#[test]
fn angles_wrap_into_half_open_ranges() {
    assert_eq!(wrap(-1e-17, 360.0), 0.0);
    assert_eq!(wrap(-90.0, 360.0), 270.0);
    assert_eq!(wrap(720.0, 360.0), 0.0);
    let s = scenario(800.0, 10.7, -0.024, 0.4, 0.4);
    // Vane 1 starts at 90°: a quarter turn later (ccw) it points at 180°.
    let quarter = 0.25 * TAU / s.omega_rad_s();
    assert!((vane_angle_rad(&s, 1, quarter) - std::f64::consts::PI).abs() < 1e-12);
    let mut cw = s.clone();
    cw.disc.sense = model::frame::Sense::Cw;
    assert!(vane_angle_rad(&cw, 1, quarter).abs() < 1e-12);
}
