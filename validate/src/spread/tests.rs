use super::*;

const SMALL: &str = r#"
seed = 4
[disc]
speed_rpm = 500.0
sense = "ccw"
cone_angle_deg = 10.7
vane_count = 4
vane_radius_m = 0.391
inner_radius_m = 0.20
vane_offset_m = -0.024
[granules]
material = "kcl"
drag_coefficient = 0.0
[feed]
radius_min_m = 0.32
radius_max_m = 0.37
sector_start_deg = 120.0
sector_width_deg = 90.0
mass_flow_kg_per_s = 0.8
[field]
discs = 2
disc_spacing_m = 1.0
forward_speed_m_s = 3.0
[trays]
span_m = 30.0
granules = 3000
"#;

fn pattern(rates: &[f64]) -> Pattern {
    let row = TrayRow::new(0.5, rates.len() as f64 / 4.0).unwrap();
    Pattern {
        row,
        rate_kg_per_m2: rates.to_vec(),
    }
}

#[test]
fn correlation_and_rms_of_known_series() {
    // Centred (−1, 0, 1) and (−1, 1, 0): Σab = 1, Σa² = Σb² = 2.
    assert!((correlation(&[1.0, 2.0, 3.0], &[1.0, 3.0, 2.0]).unwrap() - 0.5).abs() < 1e-15);
    assert!((correlation(&[1.0, 2.0, 3.0], &[-2.0, -4.0, -6.0]).unwrap() + 1.0).abs() < 1e-15);
    assert_eq!(correlation(&[1.0, 1.0], &[1.0, 2.0]), None);
    // Zeros on both sides are left out: diffs (1, −1) over a mean of 2.
    let n = normalised_rms(&[0.0, 1.0, 3.0, 0.0], &[0.0, 2.0, 2.0, 0.0]).unwrap();
    assert!((n - 0.5).abs() < 1e-15, "{n}");
}

#[test]
fn identical_patterns_score_perfectly() {
    // A triangle of base 24 trays (12 m): any pattern against itself.
    let rates: Vec<f64> = (0..40)
        .map(|k| (12.0 - (k as f64 - 19.5).abs()).max(0.0))
        .collect();
    let p = pattern(&rates);
    let s = score(&p, &p, &[4.0, 6.0, 8.0]).unwrap();
    assert!((s.correlation.unwrap() - 1.0).abs() < 1e-12);
    assert_eq!(s.normalised_rms, Some(0.0));
    assert_eq!(s.max_abs_dcv_pts.racetrack, Some(0.0));
    assert_eq!(s.max_abs_dcv_pts.to_and_fro, Some(0.0));
    // The triangle of base 2B = 12 m overlapped racetrack at B = 6 m is
    // flat: CV 0 there, and the widest admissible width is 6 m or more.
    let six = s.cv.iter().find(|c| c.working_width_m == 6.0).unwrap();
    assert!(six.truth_pct.racetrack.unwrap() < 1e-9);
    assert!(s.working_width_err_m.racetrack == Some(0.0));
}

#[test]
fn a_shifted_pattern_scores_as_computed_by_hand() {
    // Truth: one tray of 1 at tray 1 of 4; prediction: the same one tray
    // over. Correlation of (0,1,0,0) and (0,0,1,0): centred ±0.75/−0.25,
    // Σab = −0.25·(−0.25)·2 + 0.75·(−0.25)·2 = −0.25, Σa² = 0.75: −1/3.
    let t = pattern(&[0.0, 1.0, 0.0, 0.0]);
    let p = pattern(&[0.0, 0.0, 1.0, 0.0]);
    let s = score(&t, &p, &[1.0, 1.5]).unwrap();
    assert!((s.correlation.unwrap() + 1.0 / 3.0).abs() < 1e-12);
    // Two trays kept, diffs ±1, mean truth 0.5: RMS 1 / 0.5 = 2.
    assert!((s.normalised_rms.unwrap() - 2.0).abs() < 1e-12);
    // Racetrack at two trays: the truth's period is (0, 1) and the
    // prediction's (1, 0): CV 141.42 % each, ΔCV 0; at three trays (0, 1, 0)
    // and (0, 0, 1): the same. A shift moves the pattern, not its CV.
    let two = &s.cv[0];
    assert!((two.truth_pct.racetrack.unwrap() - 100.0 * 2f64.sqrt()).abs() < 1e-9);
    assert!(s.max_abs_dcv_pts.racetrack.unwrap() < 1e-9);
}

#[test]
fn true_states_land_where_the_trays_do_without_drag() {
    // Without drag the size distribution does not matter: the prediction
    // from the true outlet states flies exactly the tray test's granules.
    let s = Scenario::from_toml_str(SMALL).unwrap();
    let cfg = scenario_config(&s).unwrap().unwrap();
    assert_eq!(cfg.granules.drag_coefficient, 0.0);
    assert_eq!(cfg.field.discs, 2);
    assert_eq!(cfg.mass_flow_per_disc_kg_per_s, 0.8);
    let truth = tray_truth(&s, &cfg, 3000, 9).unwrap();
    let (p, n, shares) = true_state_prediction(&s, &cfg, 3000, 9).unwrap();
    assert!(n > 2900, "{n}");
    // Its flow: the states' mass by the polar angle of their ejection
    // point, in 5° bins from 0°.
    let o = outlet_states(&s, 3000, 9).unwrap();
    let total: f64 = o.states.iter().map(|x| x.mass_kg).sum();
    assert_eq!(shares.len(), 72);
    for (i, b) in shares.iter().enumerate() {
        let mass: f64 = o
            .states
            .iter()
            .filter(|x| {
                let a = x
                    .point_m
                    .y
                    .atan2(x.point_m.x)
                    .to_degrees()
                    .rem_euclid(360.0);
                (a / 5.0).floor() as usize == i
            })
            .map(|x| x.mass_kg)
            .sum();
        assert!((b.mass_share - mass / total).abs() < 1e-12, "bin {i}");
        assert_eq!(b.theta_vane_lo_deg, 5.0 * i as f64);
    }
    for (a, b) in truth.rate_kg_per_m2.iter().zip(&p.total.rate_kg_per_m2) {
        assert!((a - b).abs() <= 1e-9 * a.abs().max(1e-6), "{a} vs {b}");
    }
    let sc = score(&truth, &p.total, &cfg.widths_m).unwrap();
    assert!(sc.correlation.unwrap() > 1.0 - 1e-9);
    assert!(sc.max_abs_dcv_pts.racetrack.unwrap() < 1e-6);
    // All the mass on the row: 2 discs × 0.8 kg/s / 3 m/s per metre.
    let per_m = truth.mass_per_metre_kg();
    assert!((per_m - 1.6 / 3.0).abs() < 1e-9, "{per_m}");
}

#[test]
fn no_field_no_spread() {
    let mut s = Scenario::from_toml_str(SMALL).unwrap();
    s.field = None;
    assert_eq!(scenario_config(&s).unwrap(), None);
}

fn outlet(theta_vane_deg: f64) -> MeasuredOutlet {
    MeasuredOutlet {
        theta_vane_deg,
        velocity: model::kinematics::OutletVelocity {
            v_r: 10.0,
            v_t: 30.0,
            v_k: 2.0,
        },
    }
}

#[test]
fn flow_bins_keep_the_bins_with_any_share() {
    let bin = |i: usize, s: f64| FlowShare {
        theta_vane_lo_deg: 5.0 * i as f64,
        theta_vane_hi_deg: 5.0 * (i + 1) as f64,
        mass_share: s,
    };
    let of =
        |v: &[f64]| -> Vec<FlowShare> { v.iter().enumerate().map(|(i, &s)| bin(i, s)).collect() };
    let (t, r, e) = (
        of(&[0.0, 0.5, 0.5, 0.0, 0.0]),
        of(&[0.0, 0.25, 0.75, 0.0, 0.0]),
        of(&[0.0, 0.0, 0.6, 0.4, 0.0]),
    );
    let b = flow_bins(&t, &r, Some(&e));
    let lo: Vec<f64> = b.iter().map(|x| x.theta_vane_lo_deg).collect();
    assert_eq!(lo, [5.0, 10.0, 15.0]);
    assert_eq!(
        (b[0].true_share, b[0].ring_share, b[0].estimated_share),
        (0.5, 0.25, Some(0.0))
    );
    assert_eq!(b[2].estimated_share, Some(0.4));
    assert_eq!(b[2].theta_vane_hi_deg, 20.0);
    // Without an estimate: the truth's bins, the estimate absent.
    let b = flow_bins(&t, &r, None);
    assert_eq!(b.len(), 2);
    assert!(b.iter().all(|x| x.estimated_share.is_none()));
}

#[test]
fn ring_shares_bin_around_the_circle() {
    // Weight 1 each: 2.5° in bin 0; 7.5° and 9.99° in bin 1; 359.9° and
    // −0.1° (= 359.9°) in the last of 72 bins.
    let o: Vec<(f64, f64)> = [2.5, 7.5, 9.99, 359.9, -0.1]
        .into_iter()
        .map(|t| (t, 1.0))
        .collect();
    let s = ring_shares(&o, 5.0);
    assert_eq!(s.len(), 72);
    assert_eq!((s[0].theta_vane_lo_deg, s[0].theta_vane_hi_deg), (0.0, 5.0));
    assert_eq!(s[71].theta_vane_hi_deg, 360.0);
    let shares: Vec<f64> = s.iter().map(|b| b.mass_share).collect();
    assert_eq!(&shares[..2], &[0.2, 0.4]);
    assert_eq!(shares[71], 0.4);
    assert_eq!(shares.iter().sum::<f64>(), 1.0);
}

/// [`SMALL`]'s spread configuration and nominal rig.
fn small_field() -> (Resolved, Rig) {
    let s = Scenario::from_toml_str(SMALL).unwrap();
    let cfg = scenario_config(&s).unwrap().unwrap();
    let rig = sim::render::camera::rig_for_pose(&s, sim::render::camera::RigPose::Nominal).unwrap();
    (cfg, rig)
}

/// Without drag, all of both discs' mass flow lands on the row: 2 × 0.8
/// kg/s at 3 m/s per metre.
fn assert_whole_flow(p: &Prediction) {
    let per_m = p.total.mass_per_metre_kg();
    assert!((per_m - 1.6 / 3.0).abs() < 1e-9, "{per_m}");
}

#[test]
fn the_floor_prediction_carries_the_whole_flow() {
    // Outlets across 150–200° fly the mass flow of both discs: all of it
    // on the row without drag (2 × 0.8 kg/s at 3 m/s per metre), none
    // without outlets.
    let (cfg, rig) = small_field();
    let mut inputs = ImageInputs::default();
    assert!(inputs.predict_detectable(&cfg, &rig).is_none());
    inputs.detectable = (0..50).map(|k| outlet(150.0 + k as f64)).collect();
    inputs.ring = (0..50).map(|k| (150.0 + k as f64, 1.0)).collect();
    let p = inputs.predict_detectable(&cfg, &rig).unwrap();
    assert_whole_flow(&p);
}

#[test]
fn the_true_flow_prediction_carries_the_measured_lines() {
    // The measured lines (no detectable streak: the floor has nothing to
    // carry) with the ring's flow across 150–200° fly the whole mass flow
    // of both discs onto the row without drag, as the floor does.
    let (cfg, rig) = small_field();
    let mut inputs = ImageInputs::default();
    assert!(inputs.predict_true_flow(&cfg, &rig).is_none());
    inputs.exposures = vec![bootstrap::Exposure {
        lines: (0..50).map(|k| outlet(150.0 + k as f64)).collect(),
        flow: FlowTable {
            bin_deg: DEFAULT_FLOW_BIN_DEG,
            bins: Vec::new(),
        },
    }];
    inputs.ring = (0..50).map(|k| (150.0 + k as f64, 1.0)).collect();
    assert!(inputs.predict_detectable(&cfg, &rig).is_none());
    let p = inputs.predict_true_flow(&cfg, &rig).unwrap();
    assert_whole_flow(&p);
}

#[test]
fn ring_share_is_the_radial_extent_inside_the_ring() {
    use nalgebra::Point2;
    let c = Point2::new(100.0, 50.0);
    let ring = (200.0, 300.0);
    let at = |r: f64, deg: f64| {
        let a = deg.to_radians();
        c + nalgebra::Vector2::new(a.cos(), a.sin()) * r
    };
    let share = |a, b| ring_share(a, b, c, ring);
    // Radial: across the whole ring, from a quarter in, wholly outside.
    assert!((share(at(150.0, 30.0), at(350.0, 30.0)) - 1.0).abs() < 1e-12);
    assert!((share(at(225.0, 30.0), at(350.0, 30.0)) - 0.75).abs() < 1e-12);
    assert!((share(at(350.0, 30.0), at(225.0, 30.0)) - 0.75).abs() < 1e-12);
    assert_eq!(share(at(310.0, 30.0), at(400.0, 30.0)), 0.0);
    // A chord 250 px from the centre, ends 400 px out: each half crosses
    // from 250 to 300, together the ring's whole width.
    let h = (400.0_f64.powi(2) - 250.0_f64.powi(2)).sqrt();
    let foot = at(250.0, 0.0);
    let (a, b) = (
        foot + nalgebra::Vector2::new(0.0, -h),
        foot + nalgebra::Vector2::new(0.0, h),
    );
    assert!((share(a, b) - 1.0).abs() < 1e-9, "{}", share(a, b));
    // A point, and a ring of no width, hold nothing.
    assert_eq!(share(at(250.0, 0.0), at(250.0, 0.0)), 0.0);
    assert_eq!(
        ring_share(at(150.0, 0.0), at(350.0, 0.0), c, (250.0, 250.0)),
        0.0
    );
    // Ring shares weigh each bin by its crossings' shares.
    let s = ring_shares(&[(2.0, 1.0), (3.0, 0.5), (7.0, 0.5), (362.0, 2.0)], 5.0);
    assert_eq!(s.len(), 72);
    assert_eq!((s[0].mass_share, s[1].mass_share), (0.875, 0.125));
}

#[test]
fn pooled_exposures_keep_their_lines_in_order_and_combine_their_flow() {
    let line = |theta: f64| MeasuredOutlet {
        theta_vane_deg: theta,
        velocity: model::kinematics::OutletVelocity {
            v_r: 1.0,
            v_t: 2.0,
            v_k: 0.0,
        },
    };
    let exposure = |angles: &[f64], bin_deg: f64| bootstrap::Exposure {
        lines: angles.iter().map(|&a| line(a)).collect(),
        flow: FlowTable {
            bin_deg,
            bins: Vec::new(),
        },
    };
    let e = [
        exposure(&[10.0, 11.0], 5.0),
        exposure(&[], 5.0),
        exposure(&[30.0, 31.0, 32.0], 5.0),
    ];
    let (lines, flow) = bootstrap::pooled(&e).unwrap();
    let angles: Vec<f64> = lines.iter().map(|l| l.theta_vane_deg).collect();
    assert_eq!(angles, [10.0, 11.0, 30.0, 31.0, 32.0]);
    assert_eq!(flow.bin_deg, 5.0);
    // A draw takes any of them, repeats included, in its own order.
    let (lines, _) = bootstrap::pooled([&e[2], &e[0], &e[2]]).unwrap();
    let angles: Vec<f64> = lines.iter().map(|l| l.theta_vane_deg).collect();
    assert_eq!(angles, [30.0, 31.0, 32.0, 10.0, 11.0, 30.0, 31.0, 32.0]);
    // Tables of other bins do not combine, and nothing pools to nothing.
    assert!(bootstrap::pooled([&e[0], &exposure(&[1.0], 10.0)]).is_none());
    assert!(bootstrap::pooled(&[]).is_none());
}
