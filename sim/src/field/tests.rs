//! The flight to the ground through the sim's own path: closed forms
//! without drag, the twin's mirror, the step's convergence, and the
//! landings in the truth.

use super::*;
use crate::physics::{TimeWindow, simulate};
use model::frame::Sense;

/// The paper's concave KCl case (as in scenarios/paper-concave-kcl.toml).
const PAPER: &str = r#"
seed = 2026
[disc]
speed_rpm = 800.0
sense = "ccw"
cone_angle_deg = 10.7
vane_count = 4
vane_radius_m = 0.391
inner_radius_m = 0.20
vane_offset_m = -0.024
[granules]
material = "kcl"
[feed]
radius_min_m = 0.32
radius_max_m = 0.37
sector_start_deg = 120.0
sector_width_deg = 90.0
mass_flow_kg_per_s = 0.15
"#;

fn paper() -> Scenario {
    Scenario::from_toml_str(PAPER).unwrap()
}

fn quiet(_: usize) {}

#[test]
fn drag_free_landing_is_the_closed_form_for_either_sense() {
    // Without air: t = (v_z + √(v_z² + 2 g h)) / g and the landing is the
    // launch point + the ground velocity × t. With forward_deg = 90° the
    // tractor's x is world +y and its y is world −x (docs/model.md §14),
    // and the tractor's speed adds to x. For a cw disc the outlet velocity
    // is rebuilt from the truth's components: v_t runs in the rotation
    // direction, t̂ = (sin θ, −cos θ) seen from above.
    let g = 9.81;
    for sense in [Sense::Ccw, Sense::Cw] {
        let mut s = paper();
        s.disc.sense = sense;
        s.flight.air_density_kg_per_m3 = 0.0;
        let field = Field {
            disc_height_m: 0.9,
            forward_speed_m_s: 4.0,
            ..Field::default()
        };
        s.field = Some(field);
        let sim = simulate(&s, TimeWindow::exposure(&s)).unwrap();
        assert!(sim.granules.len() > 50);
        for gr in &sim.granules {
            let t = &gr.truth;
            let th = t.theta_vane_deg.to_radians();
            let (r_hat, t_hat) = (
                [th.cos(), th.sin()],
                [-sense.sign() * th.sin(), sense.sign() * th.cos()],
            );
            let v = [
                t.v_r * r_hat[0] + t.v_t * t_hat[0],
                t.v_r * r_hat[1] + t.v_t * t_hat[1],
                t.v_k,
            ];
            let e = t.ejection_point_m;
            let h = field.disc_height_m + e[2];
            let tf = (v[2] + (v[2] * v[2] + 2.0 * g * h).sqrt()) / g;
            let x = e[1] + (v[1] + field.forward_speed_m_s) * tf;
            let y = -e[0] - v[0] * tf;
            let l = gr.landing.unwrap();
            assert!((l.t_s - tf).abs() < 1e-9, "{sense:?}: t {} vs {tf}", l.t_s);
            assert!(
                (l.point.x - x).abs() < 1e-8 && (l.point.y - y).abs() < 1e-8,
                "{sense:?}: {:?} vs ({x}, {y})",
                l.point
            );
        }
    }
}

#[test]
fn throw_lands_the_outlet_states_drag_free() {
    // The tray test's path: the same closed form from its outlet states,
    // one disc, h = 0.8 m, default heading and speed.
    let mut s = paper();
    s.flight.air_density_kg_per_m3 = 0.0;
    let field = Field::default();
    let outs = outlet_states(&s, 300, 5).unwrap();
    let thrown = throw(&s, &field, 300, 5, &quiet).unwrap();
    assert_eq!(thrown.drops, 300);
    assert_eq!(thrown.stuck, outs.stuck);
    assert_eq!(thrown.landed.len(), outs.states.len());
    let g = 9.81;
    for (o, l) in outs.states.iter().zip(&thrown.landed) {
        assert_eq!(o.index, l.index);
        assert_eq!(l.disc, Disc::Measured);
        let (p, v) = (o.point_m, o.velocity_m_s);
        let h = 0.8 + p.z;
        let tf = (v.z + (v.z * v.z + 2.0 * g * h).sqrt()) / g;
        let [x, y] = l.landing_m.unwrap();
        assert!((x - (p.y + (v.y + 3.33) * tf)).abs() < 1e-8);
        assert!((y - (-p.x - v.x * tf)).abs() < 1e-8);
        assert!((l.flight_time_s.unwrap() - tf).abs() < 1e-9);
        // A sphere of KCl's 1990 kg/m³.
        let m = 1990.0 * std::f64::consts::PI / 6.0 * o.diameter_m.powi(3);
        assert!((o.mass_kg - m).abs() < 1e-18 && l.mass_kg == o.mass_kg);
    }
}

#[test]
fn outlet_states_are_the_sims_outlets() {
    // The ejection point lies on the tip circle in the ejection plane and
    // the speed is above the tip speed ω r = 32.75 m/s (the granule also
    // slides outward), below the frictionless bound ω r √2.
    let s = paper();
    let outs = outlet_states(&s, 2000, 1).unwrap();
    assert_eq!(outs.states.len() + outs.stuck, 2000);
    let tip = 800.0 * std::f64::consts::TAU / 60.0 * 0.391;
    for o in &outs.states {
        assert!((o.point_m.coords.xy().norm() - 0.391).abs() < 1e-9);
        assert!(o.point_m.z.abs() < 1e-12);
        let v = o.velocity_m_s.norm();
        assert!(v > tip && v < tip * 2f64.sqrt(), "{v}");
    }
    // Indices are the drop numbers, in order.
    assert!(outs.states.windows(2).all(|w| w[0].index < w[1].index));
    // Another seed, other granules.
    let other = outlet_states(&s, 10, 2).unwrap();
    assert_ne!(other.states[0].velocity_m_s, outs.states[0].velocity_m_s);
}

#[test]
fn the_twin_is_the_mirror_without_wind() {
    let s = paper();
    let field = Field {
        discs: 2,
        disc_spacing_m: 1.0,
        ..Field::default()
    };
    let t = throw(&s, &field, 500, 9, &quiet).unwrap();
    assert_eq!(t.landed.len(), 2 * (500 - t.stuck));
    for pair in t.landed.chunks(2) {
        let (m, w) = (pair[0], pair[1]);
        assert_eq!((m.disc, w.disc), (Disc::Measured, Disc::Twin));
        assert_eq!(m.index, w.index);
        let ([xm, ym], [xw, yw]) = (m.landing_m.unwrap(), w.landing_m.unwrap());
        // y → −y is exact in floating point: every operation is odd or
        // even in y.
        assert_eq!(xm, xw);
        assert_eq!(ym, -yw);
    }
    // A cross wind breaks the symmetry.
    let mut windy = s.clone();
    windy.flight.wind_m_s = [3.0, 0.0, 0.0];
    let t = throw(&windy, &field, 20, 9, &quiet).unwrap();
    let (m, w) = (t.landed[0], t.landed[1]);
    assert!((m.landing_m.unwrap()[1] + w.landing_m.unwrap()[1]).abs() > 0.1);
}

#[test]
fn ground_step_is_converged() {
    // The default step against one ten times finer, on the granules of the
    // paper's case with a cross wind and a head wind, and on the fastest,
    // smallest granules thrown upward hard: under 1 mm.
    let mut s = paper();
    s.flight.wind_m_s = [2.0, -3.0, 0.0];
    let ground = Ground::new(&s, Field::default());
    let outs = outlet_states(&s, 400, 3).unwrap();
    let mut worst: f64 = 0.0;
    let mut check = |p: &Point3<f64>, v: &Vector3<f64>, d: f64| {
        let a = ground.land(Disc::Measured, p, v, d).unwrap();
        let b = ground
            .land_with_step(Disc::Measured, p, v, d, GROUND_STEP_S / 10.0)
            .unwrap();
        worst = worst.max((a.point - b.point).norm());
        assert!((a.t_s - b.t_s).abs() < 1e-5);
    };
    for o in &outs.states {
        check(&o.point_m, &o.velocity_m_s, o.diameter_m);
    }
    let e = Point3::new(0.0, -0.391, 0.0);
    for (v, d) in [
        (Vector3::new(-40.0, -30.0, 15.0), 1.2e-3),
        (Vector3::new(60.0, 0.0, 5.0), 1.2e-3),
        (Vector3::new(0.0, -50.0, -2.0), 5e-3),
    ] {
        check(&e, &v, d);
    }
    assert!(worst < 1e-3, "worst {worst:e} m");
}

#[test]
fn truth_landings_only_add_fields() {
    // With a [field] the granules are the same, with a landing each.
    let s = paper();
    let mut with = s.clone();
    with.field = Some(Field::default());
    let a = simulate(&s, TimeWindow::exposure(&s)).unwrap();
    let b = simulate(&with, TimeWindow::exposure(&with)).unwrap();
    assert_eq!(a.granules.len(), b.granules.len());
    for (ga, gb) in a.granules.iter().zip(&b.granules) {
        assert!(ga.landing.is_none());
        let l = gb.landing.unwrap();
        assert_eq!(ga.truth, gb.truth);
        assert_eq!(ga.t_pickup_s, gb.t_pickup_s);
        // Thrown backwards (default heading) from 0.8 m, with drag.
        assert!(l.point.x < -3.0 && l.point.x > -40.0, "{:?}", l.point);
        assert!(l.t_s > 0.2 && l.t_s < 3.0);
    }
}

#[test]
fn throw_refuses_bad_counts_naming_them() {
    let s = paper();
    let e = throw(&s, &Field::default(), 0, 1, &quiet).unwrap_err();
    assert!(e.to_string().contains("granules"), "{e}");
    let bad = Field {
        disc_height_m: -1.0,
        ..Field::default()
    };
    let e = throw(&s, &bad, 10, 1, &quiet).unwrap_err();
    assert!(e.to_string().contains("field.disc_height_m"), "{e}");
}
