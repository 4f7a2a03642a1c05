use super::*;
use crate::synth::{add_noise, draw_line};
use model::frame::Sense;
use nalgebra::Vector2;

/// A trajectory row with only what the flow estimator reads filled in.
fn trajectory(theta_vane_deg: f64, theta_out_deg: f64, v_h: f64) -> Trajectory {
    let th = theta_out_deg.to_radians();
    Trajectory {
        theta_vane_deg,
        theta_out_im_deg: theta_out_deg,
        theta_out_deg,
        omega_out_deg: 0.0,
        v_r: v_h * th.sin(),
        v_t: v_h * th.cos(),
        v_k: 0.0,
        speed: v_h,
        rho_px: 0.0,
        theta_t_deg: 0.0,
        pixels: 0,
        rms_px: 0.0,
        segment_raw_px: [[0.0; 2]; 2],
        segment_ideal_px: [[0.0; 2]; 2],
        ejection_point_ideal_px: [0.0; 2],
        theta_out_sd_deg: 0.0,
        overlap: 0,
        quality: Default::default(),
    }
}

/// Crossings of the given streak counts (nothing lit).
fn crossed(streaks: &[f64]) -> Vec<super::crossings::Crossed> {
    streaks
        .iter()
        .map(|&streaks| super::crossings::Crossed {
            streaks,
            ..Default::default()
        })
        .collect()
}

fn rig(sense: Sense) -> Rig {
    let text = model::rig::EXAMPLE_RIG
        .replace(
            "dist = [-0.08, 0.01, 0.0, 0.0, 0.0]",
            "dist = [0.0, 0.0, 0.0, 0.0, 0.0]",
        )
        .replace(
            "sense = \"ccw\"",
            &format!(
                "sense = \"{}\"",
                if sense == Sense::Cw { "cw" } else { "ccw" }
            ),
        );
    Rig::from_toml_str(&format!(
        "{text}\n[measurement]\nring_inner_px = 380.0\nring_width_px = 80.0\n"
    ))
    .unwrap()
}

/// Draws `granules` coincident streaks leaving the vane circle at world
/// angle `theta_vane_deg` with apparent outlet angle `theta_out_deg` (from
/// the tangent, along the rotation), each depositing light ∝ 1 / v_h per
/// unit length (a granule of the same brightness moving at v_h). The
/// geometry is written here from the frame's definition (x = u − c_u,
/// y = −s (v − c_v)), not from the estimator's mapping.
fn streak(
    img: &mut GrayImage,
    rig: &Rig,
    theta_vane_deg: f64,
    theta_out_deg: f64,
    v_h: f64,
    granules: f64,
) {
    let [a, b] = streak_ends(rig, theta_vane_deg, theta_out_deg);
    draw_line(img, a, b, 1.0, granules * 400.0 / v_h);
}

/// The ends of [`streak`]'s line: on the vane circle and 400 px along.
fn streak_ends(rig: &Rig, theta_vane_deg: f64, theta_out_deg: f64) -> [[f64; 2]; 2] {
    let s = rig.disc.sense.sign();
    let r = rig.vane_radius_px();
    let th = s * theta_vane_deg.to_radians();
    let o = theta_out_deg.to_radians();
    let (er, et) = ([th.cos(), th.sin()], [-th.sin(), th.cos()]);
    let at = |len: f64| {
        let x = r * er[0] + len * (o.sin() * er[0] + o.cos() * et[0]);
        let y = r * er[1] + len * (o.sin() * er[1] + o.cos() * et[1]);
        [rig.disc.center_px[0] + x, rig.disc.center_px[1] - s * y]
    };
    [at(0.0), at(400.0)]
}

fn check_two_overlapping_streaks(sense: Sense) {
    // One granule at 102.5° (θ_out 30°, 20 m/s); three coincident granules
    // at 222.5° (θ_out 50°, 40 m/s), which the line detector resolves as one
    // line. True mass shares: 1/4 and 3/4.
    let rig = rig(sense);
    let mut img = GrayImage::filled(rig.image.width_px, rig.image.height_px, 10.0);
    streak(&mut img, &rig, 102.5, 30.0, 20.0, 1.0);
    streak(&mut img, &rig, 222.5, 50.0, 40.0, 3.0);
    add_noise(&mut img, 0.5, 7);
    let lines = [trajectory(102.5, 30.0, 20.0), trajectory(222.5, 50.0, 40.0)];
    let flow = angular_flow(&img, None, &rig, &lines, 5.0).unwrap();
    let share = |deg: f64| flow.bins[(deg / 5.0) as usize].mass_share;
    assert!(
        (share(102.5) - 0.25).abs() < 0.01,
        "{sense:?}: {}",
        share(102.5)
    );
    assert!(
        (share(222.5) - 0.75).abs() < 0.01,
        "{sense:?}: {}",
        share(222.5)
    );
    let elsewhere: f64 =
        flow.bins.iter().map(|b| b.mass_share).sum::<f64>() - share(102.5) - share(222.5);
    assert!(elsewhere < 0.005, "{elsewhere}");
    assert!(flow.bins.iter().all(|b| (b.coverage - 1.0).abs() < 1e-12));
    // The count estimator sees one line each: 1/2, 1/2.
    let counts = count_shares(&lines, 5.0);
    assert_eq!((counts[20], counts[44]), (0.5, 0.5));
}

/// The shares of [`check_two_overlapping_streaks`]'s streaks on a ground
/// whose brightness rises by 12 levels across the ring (inner edge to
/// outer), the light's share elsewhere and the streak light's (over the
/// background between the streaks): against a reference frame of the same
/// ground (its own noise) when `with_reference`.
fn on_a_graded_ground(with_reference: bool) -> (f64, f64, f64, f64) {
    let rig = rig(Sense::Ccw);
    let (w, h) = (rig.image.width_px, rig.image.height_px);
    let c = rig.disc.center_px;
    let mut ground = GrayImage::filled(w, h, 0.0);
    for (i, v) in ground.data.iter_mut().enumerate() {
        let (u, y) = ((i % w as usize) as f64, (i / w as usize) as f64);
        let r = (u - c[0]).hypot(y - c[1]);
        *v = (10.0 + 12.0 * ((r - 380.0) / 80.0).clamp(0.0, 1.0)) as f32;
    }
    let mut img = ground.clone();
    streak(&mut img, &rig, 102.5, 30.0, 20.0, 1.0);
    streak(&mut img, &rig, 222.5, 50.0, 40.0, 3.0);
    add_noise(&mut img, 0.5, 7);
    let mut reference = ground;
    add_noise(&mut reference, 0.5, 8);
    let lines = [trajectory(102.5, 30.0, 20.0), trajectory(222.5, 50.0, 40.0)];
    let flow = angular_flow(
        &img,
        with_reference.then_some(&reference),
        &rig,
        &lines,
        5.0,
    )
    .unwrap();
    let share = |deg: f64| flow.bins[(deg / 5.0) as usize].mass_share;
    let total: f64 = flow.bins.iter().map(|b| b.mass_share).sum();
    let streak: Vec<f64> = flow.bins.iter().map(|b| b.streak_light.max(0.0)).collect();
    let streak_total: f64 = streak.iter().sum();
    let streak_in = streak[20] + streak[44];
    (
        share(102.5),
        share(222.5),
        total - share(102.5) - share(222.5),
        1.0 - streak_in / streak_total,
    )
}

#[test]
fn a_reference_frame_takes_the_ground_out_of_the_light() {
    // True shares 1/4 and 3/4, nothing elsewhere. Against the reference
    // they come back as on a flat ground.
    let (a, b, elsewhere, streak_elsewhere) = on_a_graded_ground(true);
    assert!(
        (a - 0.25).abs() < 0.01 && (b - 0.75).abs() < 0.01,
        "{a} {b}"
    );
    assert!(elsewhere < 0.005, "{elsewhere}");
    assert!(streak_elsewhere < 0.005, "{streak_elsewhere}");
    // Without it, the graded ground lights every vane angle: the sectors'
    // clipped means leave a tenth of the light where no granule is, and
    // their low quantiles, at the ring's dark inner edge, most of it.
    let (_, _, elsewhere, streak_elsewhere) = on_a_graded_ground(false);
    assert!(elsewhere > 0.1, "{elsewhere}");
    assert!(streak_elsewhere > 0.5, "{streak_elsewhere}");
}

#[test]
fn a_reference_frame_is_the_mean_of_frames_of_the_image_size() {
    let f = |v: [f32; 2]| GrayImage {
        width: 2,
        height: 1,
        data: v.to_vec(),
    };
    let mean = reference_frame(&[f([1.0, 4.0]), f([3.0, 8.0])]).unwrap();
    assert_eq!((mean.width, mean.height, mean.data), (2, 1, vec![2.0, 6.0]));
    let e = reference_frame(&[]).unwrap_err().to_string();
    assert!(e.contains("background"), "{e}");
    let tall = GrayImage::filled(1, 2, 0.0);
    let e = reference_frame(&[f([1.0, 4.0]), tall])
        .unwrap_err()
        .to_string();
    assert!(e.contains("background") && e.contains("1 x 2"), "{e}");
    // The measurement refuses a reference of another size than its image.
    let rig = rig(Sense::Ccw);
    let img = GrayImage::filled(rig.image.width_px, rig.image.height_px, 10.0);
    let small = GrayImage::filled(4, 4, 10.0);
    let lines = [trajectory(102.5, 30.0, 20.0)];
    let e = angular_flow(&img, Some(&small), &rig, &lines, 5.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("background") && e.contains("4 x 4"), "{e}");
    // A frame of other settings: 16 bits against the image's 8 (×16).
    let sixteen = GrayImage::filled(rig.image.width_px, rig.image.height_px, 160.0);
    let e = angular_flow(&img, Some(&sixteen), &rig, &lines, 5.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("background") && e.contains("160"), "{e}");
    // Within the bound it is taken (a level 3× the image's, here).
    let bright = GrayImage::filled(rig.image.width_px, rig.image.height_px, 30.0);
    assert!(angular_flow(&img, Some(&bright), &rig, &lines, 5.0).is_ok());
}

#[test]
fn light_is_unbiased_where_streaks_overlap_and_counts_are_not() {
    check_two_overlapping_streaks(Sense::Ccw);
}

#[test]
fn a_clockwise_disc_is_the_mirror_image() {
    check_two_overlapping_streaks(Sense::Cw);
}

#[test]
fn streak_position_along_the_ring() {
    // A tangential streak (θ_out = 0) from R: at distance s, r = √(R² + s²)
    // and it has turned atan(s / R), with cos α = s / r.
    let (r_v, s) = (300.0f64, 400.0f64);
    let r = (r_v * r_v + s * s).sqrt();
    let (delta, cos_a) = along(r_v, 0.0, r);
    assert!((delta - (s / r_v).atan()).abs() < 1e-12);
    assert!((cos_a - s / r).abs() < 1e-12);
    // A radial streak does not turn and crosses the ring head-on.
    let (delta, cos_a) = along(r_v, std::f64::consts::FRAC_PI_2, 450.0);
    assert!(delta.abs() < 1e-12 && (cos_a - 1.0).abs() < 1e-12);
}

#[test]
fn csv_round_trip_and_combination() {
    let lines = [trajectory(12.0, 30.0, 20.0)];
    let a = FlowTable::from_light(
        90.0,
        [vec![1.0, 3.0, 0.0, 0.0], vec![1.0; 4]],
        crossed(&[2.0, 0.0, 0.0, 0.0]),
        &lines,
    );
    let mut b = FlowTable::from_light(
        90.0,
        [vec![0.0, 1.0, 0.0, -1.0], vec![1.0; 4]],
        crossed(&[1.0, 1.0, 0.0, 0.0]),
        &[],
    );
    let mut a = a;
    a.bins[1].streak_light = 2.5;
    a.bins[1].set_brightness(vec![3.0, 4.0, 5.0]);
    b.bins[1].streak_light = 0.5;
    b.bins[1].set_brightness(vec![8.0]);
    assert_eq!(a.bins[1].mass_share, 0.75);
    let back = FlowTable::from_csv(&a.to_csv(Some(2.0))).unwrap();
    assert_eq!(back.bins.len(), 4);
    assert_eq!(back.bins[1].mass_share, 0.75);
    assert_eq!(back.bins[0].lines, 1);
    assert_eq!(back.bins[2].mean_speed, None);
    assert_eq!(back.crossing_shares(), vec![1.0, 0.0, 0.0, 0.0]);
    assert_eq!(
        (back.bins[1].streak_light, back.bins[1].bright_lines),
        (2.5, 3)
    );
    assert_eq!(back.bins[1].line_brightness, Some(4.0));
    assert_eq!(back.bins[1].brightness_values, vec![3.0, 4.0, 5.0]);
    assert_eq!(back.bins[0].line_brightness, None);
    assert!(back.bins[0].brightness_values.is_empty());
    // Light adds: 1, 4, 0, −1 → shares 1/5, 4/5 (negative light is no flow).
    let c = FlowTable::combine(&[a.clone(), b]).unwrap();
    assert_eq!(c.bins[0].mass_share, 0.2);
    assert_eq!(c.bins[1].mass_share, 0.8);
    assert_eq!(c.bins[3].mass_share, 0.0);
    // Streak light and lines add; their brightness values are
    // merged in order and their mean is over the lines: (3 · 4 + 1 · 8) / 4.
    assert_eq!((c.bins[1].streak_light, c.bins[1].bright_lines), (3.0, 4));
    assert_eq!(c.bins[1].line_brightness, Some(5.0));
    assert_eq!(c.bins[1].brightness_values, vec![3.0, 4.0, 5.0, 8.0]);
    // Crossings add too: 3, 1 → 3/4, 1/4.
    assert_eq!(c.crossing_shares(), vec![0.75, 0.25, 0.0, 0.0]);
    // A flow.csv from before the values column holds the mean once per
    // line; a bad cell is an error naming the column.
    let csv = a.to_csv(None);
    let drop_col = |text: &str, col: usize| {
        text.lines()
            .map(|l| {
                let mut f: Vec<&str> = l.split(',').collect();
                f.remove(col);
                f.join(",") + "\n"
            })
            .collect::<String>()
    };
    let col = csv
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|h| h == "line_brightness_values")
        .unwrap();
    let old = FlowTable::from_csv(&drop_col(&csv, col)).unwrap();
    assert_eq!(old.bins[1].brightness_values, vec![4.0; 3]);
    // One from before the columns' names changed (isolated_*) reads the
    // same.
    let renamed = csv.replacen(
        "bright_lines,line_brightness,line_brightness_values",
        "isolated_lines,isolated_brightness,isolated_brightness_values",
        1,
    );
    assert_ne!(renamed, csv);
    assert_eq!(
        FlowTable::from_csv(&renamed).unwrap(),
        FlowTable::from_csv(&csv).unwrap()
    );
    // Such a file claiming more lines than a bin can hold is refused, not
    // allocated.
    let mut huge = a.clone();
    huge.bins[1].bright_lines = usize::MAX / 2;
    let e = FlowTable::from_csv(&drop_col(&huge.to_csv(None), col))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bright_lines") && e.contains("0 to 1000000"),
        "{e}"
    );
    for (cell, why) in [
        ("3 x 5", "line_brightness_values x"),
        ("3 4", "holds 2 values"),
    ] {
        let bad = csv.replacen("3.000000000e0 4.000000000e0 5.000000000e0", cell, 1);
        let e = FlowTable::from_csv(&bad).unwrap_err().to_string();
        assert!(e.contains("flow.csv line 3") && e.contains(why), "{e}");
    }
    // A flow.csv from before the crossings column reads with none.
    let old = a
        .to_csv(None)
        .replace(",crossings", "")
        .replace(",2.0000,", ",")
        .replace(",0.0000,", ",");
    let back = FlowTable::from_csv(&old).unwrap();
    assert!(back.bins.iter().all(|b| b.crossings == 0.0));
    assert_eq!(back.bins[0].lines, 1);
    assert!(FlowTable::from_csv("theta_vane_lo_deg\n1\n").is_err());
}

/// `count` streaks leaving the vane circle at vane angles drawn uniformly
/// in `[lo, hi)` degrees (θ_out 30°), each of peak `amplitude` drawn in
/// [0.5, 1.5]·`peak`, on a noisy background: a Poisson-like bundle whose
/// streaks overlap at random.
fn random_bundle(rig: &Rig, count: usize, lo: f64, hi: f64, peak: f64, seed: u64) -> GrayImage {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut img = GrayImage::filled(rig.image.width_px, rig.image.height_px, 10.0);
    for _ in 0..count {
        let th = lo + (hi - lo) * rng.random::<f64>();
        let a = peak * (0.5 + rng.random::<f64>());
        streak(&mut img, rig, th, 30.0, 400.0 / a, 1.0);
    }
    add_noise(&mut img, 0.5, seed);
    img
}

/// Lines for the shape of the bins 18 to 25 (vane angles 90° to 130°).
fn bundle_lines() -> Vec<Trajectory> {
    (18..26)
        .map(|b| trajectory(b as f64 * 5.0 + 2.5, 30.0, 20.0))
        .collect()
}

/// The crossings of bins 18 to 25, and of all the others.
fn bundle_crossings(flow: &FlowTable) -> (f64, f64) {
    let (mut inside, mut outside) = (0.0, 0.0);
    for (b, bin) in flow.bins.iter().enumerate() {
        if (18..26).contains(&b) {
            inside += bin.crossings;
        } else {
            outside += bin.crossings;
        }
    }
    (inside, outside)
}

#[test]
fn crossings_per_streak_do_not_depend_on_the_density() {
    // Streaks of a 40° sector drawn at random places: at 12 they rarely
    // overlap, at 36 most runs on a circle hold several. What the flow
    // needs is a count proportional to the streaks whatever their
    // overlap: the crossings per streak agree at both densities to 10 %
    // (averaged over 8 images each). Their scale is not 1: on arcs of a
    // few streaks' width, 1 / (1 − f) of each bin's own lit fraction
    // overcounts by a similar 25–35 % at both densities, and only the
    // shares are used.
    let rig = rig(Sense::Ccw);
    let lines = bundle_lines();
    let per_streak = |count: usize| {
        let mut est = 0.0;
        for seed in 0..8 {
            let img = random_bundle(&rig, count, 90.0, 130.0, 30.0, 100 + seed);
            let flow = angular_flow(&img, None, &rig, &lines, 5.0).unwrap();
            let (inside, outside) = bundle_crossings(&flow);
            est += inside;
            assert!(outside < 0.5, "{count}: {outside}");
        }
        est / 8.0 / count as f64
    };
    let (sparse, dense) = (per_streak(12), per_streak(36));
    assert!((dense / sparse - 1.0).abs() < 0.1, "{sparse} {dense}");
    assert!((1.0..1.5).contains(&sparse), "{sparse}");
}

#[test]
fn a_crossing_count_depends_little_on_brightness() {
    // The same streak positions, dim and 20× brighter (lighting their
    // tails twice as wide, which the Boolean model cancels in theory):
    // the counts agree to 30 % (they differ by ~25 %: the bins' arcs are
    // short for the wider runs). The light would differ 20×.
    let rig = rig(Sense::Ccw);
    let lines = bundle_lines();
    let (mut dim, mut bright) = (0.0, 0.0);
    for seed in 0..6 {
        for (peak, out) in [(15.0, &mut dim), (300.0, &mut bright)] {
            let img = random_bundle(&rig, 24, 90.0, 130.0, peak, 200 + seed);
            let flow = angular_flow(&img, None, &rig, &lines, 5.0).unwrap();
            *out += bundle_crossings(&flow).0;
        }
    }
    assert!((bright / dim - 1.0).abs() < 0.3, "{dim} {bright}");
}

#[test]
fn corrected_lines_divide_by_the_efficiency_fitted_against_the_lit_fraction() {
    // Four bins: lines / crossings = 1 − 0.5 f exactly (f = 0, 0.2, 0.4,
    // 0.8 → efficiency 1, 0.9, 0.8, 0.6), so the fit is a = 1, b = −0.5,
    // and the corrected counts are the crossings themselves: 20, 30, 40,
    // 50 → shares 1/7, 3/14, 2/7, 5/14. A fifth bin of 4 lines is left
    // out of the fit (fewer than MIN_FIT_LINES) but corrected by it.
    let mut t = FlowTable::from_light(
        72.0,
        [vec![1.0; 5], vec![1.0; 5]],
        crossed(&[20.0, 30.0, 40.0, 50.0, 8.0]),
        &[],
    );
    for (b, (lines, f)) in
        t.bins
            .iter_mut()
            .zip([(20, 0.0), (27, 0.2), (32, 0.4), (30, 0.8), (4, 0.4)])
    {
        b.lines = lines;
        b.lit_fraction = f;
        b.ring_samples = 100.0;
    }
    let (a, slope) = t.efficiency_fit().unwrap();
    assert!(
        (a - 1.0).abs() < 1e-12 && (slope + 0.5).abs() < 1e-12,
        "{a} {slope}"
    );
    let s = t.corrected_line_shares();
    let want = [20.0, 30.0, 40.0, 50.0, 5.0];
    let total: f64 = want.iter().sum();
    for (got, w) in s.iter().zip(want) {
        assert!((got - w / total).abs() < 1e-12, "{got} {}", w / total);
    }
    // The lit fraction pools over exposures by their samples.
    let mut u = t.clone();
    u.bins[0].lit_fraction = 0.5;
    u.bins[0].ring_samples = 300.0;
    let c = FlowTable::combine(&[t.clone(), u]).unwrap();
    assert!((c.bins[0].lit_fraction - 0.375).abs() < 1e-12);
    assert_eq!(c.bins[0].ring_samples, 400.0);
    // It reads back from flow.csv.
    let back = FlowTable::from_csv(&c.to_csv(None)).unwrap();
    assert!((back.bins[0].lit_fraction - 0.375).abs() < 1e-6);
    assert_eq!(back.bins[0].ring_samples, 400.0);
    // Fewer than three bins to fit: the plain line shares.
    t.bins.truncate(2);
    assert_eq!(t.efficiency_fit(), None);
    assert_eq!(t.corrected_line_shares(), t.line_shares());
}

#[test]
fn streak_light_counts_granules_whatever_their_brightness() {
    // Two groups of six granules at θ_out 30°, the second lit 3× as
    // brightly: in each, three isolated streaks (5–12° apart in vane
    // angle) and three coincident ones (one line, its overlap set). True
    // shares 1/2 and 1/2. The light gives 1/4 and 3/4 (it follows the
    // lighting), the lines 4/8 and 4/8 by luck of the layout only; the
    // streak light divides each group's light by its lines' brightness
    // (in each, 1, 1, 1 and 3 times one streak's: 6 streaks read as 4) and
    // gives 1/2 and 1/2.
    let rig = rig(Sense::Ccw);
    let mut img = GrayImage::filled(rig.image.width_px, rig.image.height_px, 10.0);
    let mut lines = Vec::new();
    for (centre, lit) in [(100.0, 1.0), (220.0, 3.0)] {
        for d in [-12.5, -7.5, 7.5] {
            let th = centre + d;
            streak(&mut img, &rig, th, 30.0, 20.0, lit);
            let mut t = trajectory(th, 30.0, 20.0);
            t.segment_ideal_px = streak_ends(&rig, th, 30.0);
            lines.push(t);
        }
        streak(&mut img, &rig, centre, 30.0, 20.0, 3.0 * lit);
        let mut t = trajectory(centre, 30.0, 20.0);
        t.segment_ideal_px = streak_ends(&rig, centre, 30.0);
        t.overlap = 1;
        lines.push(t);
    }
    add_noise(&mut img, 0.5, 11);
    let flow = angular_flow(&img, None, &rig, &lines, 5.0).unwrap();
    let group = |shares: &[f64], lo: usize, hi: usize| shares[lo..hi].iter().sum::<f64>();
    let streak = flow.streak_light_shares();
    let light: Vec<f64> = flow.bins.iter().map(|b| b.mass_share).collect();
    let (a, b) = (group(&streak, 16, 23), group(&streak, 40, 47));
    assert!((a - 0.5).abs() < 0.03 && (b - 0.5).abs() < 0.03, "{a} {b}");
    assert!((a + b - 1.0).abs() < 1e-9, "{a} {b}");
    let (la, lb) = (group(&light, 16, 23), group(&light, 40, 47));
    assert!(
        (la - 0.25).abs() < 0.03 && (lb - 0.75).abs() < 0.03,
        "{la} {lb}"
    );
    // Each line is seen, with the brightness its lighting gives.
    assert_eq!(flow.bins.iter().map(|b| b.bright_lines).sum::<usize>(), 8);
    // A line sharing its strip with more than MAX_OVERLAP others gives
    // none: the coincident lines marked so leave the isolated six.
    let mut crowded = lines.clone();
    for t in crowded.iter_mut().filter(|t| t.overlap == 1) {
        t.overlap = streak_light::MAX_OVERLAP + 1;
    }
    let few = angular_flow(&img, None, &rig, &crowded, 5.0).unwrap();
    assert_eq!(few.bins.iter().map(|b| b.bright_lines).sum::<usize>(), 6);
    // A line with another alongside it (a twin 0.05° of vane angle off,
    // within a cut's half width of its middle) gives none, nor does the
    // twin: the cut across either holds both ridges.
    let mut twinned = lines.clone();
    let mut twin = lines[0].clone();
    twin.theta_vane_deg += 0.05;
    twin.segment_ideal_px = streak_ends(&rig, 100.0 - 12.5 + 0.05, 30.0);
    twinned.push(twin);
    let alongside = angular_flow(&img, None, &rig, &twinned, 5.0).unwrap();
    assert_eq!(
        alongside.bins.iter().map(|b| b.bright_lines).sum::<usize>(),
        7
    );
    let bright = |bin: usize| flow.bins[bin].line_brightness.unwrap();
    assert!(
        (bright(42) / bright(18) - 3.0).abs() < 0.1,
        "{} {}",
        bright(18),
        bright(42)
    );
}

fn literal_shares(light: &[f64], values: &[Vec<f64>]) -> Vec<f64> {
    let bins: Vec<(f64, &[f64])> = light
        .iter()
        .zip(values)
        .map(|(l, v)| (*l, v.as_slice()))
        .collect();
    streak_light::shares(&bins)
}

#[test]
fn streak_light_shares_of_a_literal_table() {
    // 72 bins; light 100 in bin 10 (3 lines of brightness 10:
    // 10 streaks), 100 in bin 40 (3 of brightness 20: 5 streaks), 50 in
    // bin 12 (no line of its own; bin 10's, two bins away, are its pool:
    // 5 streaks), 80 in bin 60 (no line within 6 bins: none).
    let mut light = vec![0.0; 72];
    let mut values: Vec<Vec<f64>> = vec![Vec::new(); 72];
    (light[10], values[10]) = (100.0, vec![10.0; 3]);
    light[12] = 50.0;
    (light[40], values[40]) = (100.0, vec![20.0; 3]);
    light[60] = 80.0;
    values[67] = vec![7.0; 5];
    let s = literal_shares(&light, &values);
    let want = [(10, 0.5), (12, 0.25), (40, 0.25), (60, 0.0)];
    for (b, w) in want {
        assert!((s[b] - w).abs() < 1e-12, "bin {b}: {}", s[b]);
    }
    assert!((s.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    // Three bins: the pool is the bin and its neighbours, never a bin twice.
    let s = literal_shares(&[1.0, 2.0, 0.0], &[vec![1.0; 3], vec![], vec![]]);
    assert!((s[0] - 1.0 / 3.0).abs() < 1e-12 && (s[1] - 2.0 / 3.0).abs() < 1e-12);
}

#[test]
fn a_one_sided_pool_follows_the_brightness_gradient() {
    // The edge of a flow sector: bins 20 to 26 hold 3 lines
    // each, brightness 10 + 2 (b − 20), and the light of 5 streaks each;
    // bin 19 the light of 5 streaks of brightness 8 and no line. Its pool
    // (bins 13 to 25) is one-sided: the pool's mean (15) would give it
    // 40 / 15 = 2.7 streaks, the fitted line gives 8 and 5 streaks, so
    // all eight bins hold 1/8 of the flow.
    let mut light = vec![0.0; 72];
    let mut values: Vec<Vec<f64>> = vec![Vec::new(); 72];
    for b in 20..=26 {
        let bright = 10.0 + 2.0 * (b - 20) as f64;
        (light[b], values[b]) = (5.0 * bright, vec![bright; 3]);
    }
    light[19] = 40.0;
    let s = literal_shares(&light, &values);
    for (b, x) in s.iter().enumerate() {
        let want = if (19..=26).contains(&b) { 0.125 } else { 0.0 };
        assert!((x - want).abs() < 1e-12, "bin {b}: {x}");
    }
    // Weighted by the bins' line counts: bins 30 (one line of 10), 31
    // (one of 14) and 32 (two of 14), read at bin 31: Σw 4, Σwx 1, Σwy 52,
    // Σwx² 3, Σwxy 18, so (3 · 52 − 1 · 18) / (4 · 3 − 1) = 138 / 11 (the
    // unweighted line: 38 / 3).
    let mut v: Vec<Vec<f64>> = vec![Vec::new(); 72];
    (v[30], v[31], v[32]) = (vec![10.0], vec![14.0], vec![14.0; 2]);
    let refs: Vec<&[f64]> = v.iter().map(Vec::as_slice).collect();
    let at31 = streak_light::pooled_brightness(&refs, 31, 6).unwrap();
    assert!((at31 - 138.0 / 11.0).abs() < 1e-12, "{at31}");
    // Far from its pool the line is kept within twice the pool's mean:
    // bins 30 (10) and 31 (30), three lines each, read at bin 36 give
    // 10 + 20 · 6 = 130, kept at 2 × 20.
    (v[30], v[31], v[32]) = (vec![10.0; 3], vec![30.0; 3], vec![]);
    let refs: Vec<&[f64]> = v.iter().map(Vec::as_slice).collect();
    let far = streak_light::pooled_brightness(&refs, 36, 6).unwrap();
    assert!((far - 40.0).abs() < 1e-12, "{far}");
    // Too few lines in the pool: none.
    assert_eq!(streak_light::pooled_brightness(&refs, 50, 6), None);
    // Lines at the noise level, brightness ≤ 0 on average: the pool's mean,
    // and no share from it (no bound to keep the line within).
    let mut v: Vec<Vec<f64>> = vec![Vec::new(); 72];
    (v[40], v[41]) = (vec![-3.0, -1.0, 1.0], vec![-2.0; 3]);
    let refs: Vec<&[f64]> = v.iter().map(Vec::as_slice).collect();
    let m = streak_light::pooled_brightness(&refs, 43, 6).unwrap();
    assert!((m + 1.5).abs() < 1e-12, "{m}");
    let s = streak_light::shares(&[(5.0, &[-1.0, -1.0, -1.0][..]), (0.0, &[]), (0.0, &[])]);
    assert_eq!(s, vec![0.0; 3]);
}

#[test]
fn a_blend_among_the_bright_lines_is_trimmed_away() {
    // Two bins 180° apart, each with light 90 and a pool of ten isolated
    // lines of brightness 9; in bin 0 one of them is two coincident
    // streaks fitted as one (18). The tenth trimmed off each end drops it
    // (and one 9): both bins hold 10 streaks, shares ½ and ½; the plain
    // mean (9.9) would give bin 0 only 10 / 1.1 ≈ 9.09 of them.
    let mut blend = vec![9.0; 9];
    blend.push(18.0);
    let plain = vec![9.0; 10];
    let mut bins: Vec<(f64, &[f64])> = vec![(0.0, &[]); 72];
    bins[0] = (90.0, &blend);
    bins[36] = (90.0, &plain);
    let s = streak_light::shares(&bins);
    assert!(
        (s[0] - 0.5).abs() < 1e-12 && (s[36] - 0.5).abs() < 1e-12,
        "{} {}",
        s[0],
        s[36]
    );
    // The trimmed mean itself: ⌊n / 10⌋ off each end.
    let one_to_ten: Vec<f64> = (1..=10).map(f64::from).collect();
    assert_eq!(streak_light::trimmed_mean(&one_to_ten), Some(5.5));
    assert_eq!(streak_light::trimmed_mean(&[1.0, 4.0]), Some(2.5));
    let nineteen: Vec<f64> = (1..=19).map(f64::from).collect();
    // 19 values: one off each end, 2..=18, mean 10.
    assert_eq!(streak_light::trimmed_mean(&nineteen), Some(10.0));
    assert_eq!(streak_light::trimmed_mean(&[]), None);
}

/// A cut of `2 CUT_HALF + 1` samples every 0.5 px: `f` at each offset.
fn literal_cut(f: impl Fn(f64) -> f64) -> Vec<f64> {
    let c = streak_light::CUT_HALF as f64;
    (0..2 * streak_light::CUT_HALF + 1)
        .map(|i| f((i as f64 - c) * 0.5))
        .collect()
}

#[test]
fn cut_light_of_a_gaussian_ridge() {
    // A ridge of amplitude 40 and σ 1.2 px centred 0.3 px off the line, on
    // a level of 10: its light is 40 σ √(2π), whatever the level.
    let g = |x: f64, a: f64, m: f64, s: f64| a * (-(x - m).powi(2) / (2.0 * s * s)).exp();
    let want = 40.0 * 1.2 * std::f64::consts::TAU.sqrt();
    let got = streak_light::cut_light(&literal_cut(|x| 10.0 + g(x, 40.0, 0.3, 1.2))).unwrap();
    assert!((got - want).abs() < 1e-6 * want, "{got} {want}");
    // A neighbour of amplitude 60 whose ridge lies 7 px to one side, its
    // flank inside the cut (1.6 % of the ridge's light there): within 5 %.
    // Closer it is not: at 6 px (10.6 % inside) the flank lifts the fitted
    // constant and the light reads 20 % low.
    let beside = literal_cut(|x| 10.0 + g(x, 40.0, 0.0, 1.2) + g(x, 60.0, 7.0, 1.2));
    let got = streak_light::cut_light(&beside).unwrap();
    assert!((got - want).abs() < 0.05 * want, "{got} {want}");
    // A ridge 2 px off the line is another streak's, and a flat cut has
    // none: no light.
    assert_eq!(
        streak_light::cut_light(&literal_cut(|x| 10.0 + g(x, 40.0, 2.0, 1.2))),
        None
    );
    assert_eq!(streak_light::cut_light(&literal_cut(|_| 10.0)), None);
}

#[test]
fn pooled_variance_of_a_literal_pool() {
    // Bins 30 ([8, 12]), 31 ([14]) and 32 ([13, 15]) read at 31: bin means
    // 10, 14, 14; within-bin squares 8 + 0 + 2 over 1 + 0 + 1 degrees of
    // freedom, s² = 5; weights 2, 1, 2 at x = −1, 0, 1: Σw 5, Σwx 0,
    // Σwx² 4, so var = 5 · 4 / (5 · 4 − 0) = 1.
    let mut v: Vec<Vec<f64>> = vec![Vec::new(); 72];
    (v[30], v[31], v[32]) = (vec![8.0, 12.0], vec![14.0], vec![13.0, 15.0]);
    let refs: Vec<&[f64]> = v.iter().map(Vec::as_slice).collect();
    let var = streak_light::pooled_variance(&refs, 31, 6);
    assert!((var - 1.0).abs() < 1e-12, "{var}");
    // All in one bin, [8, 12] alone at bin 30: s² = 8 / 1, over Σw = 2.
    (v[31], v[32]) = (vec![], vec![]);
    let refs: Vec<&[f64]> = v.iter().map(Vec::as_slice).collect();
    assert!((streak_light::pooled_variance(&refs, 30, 6) - 4.0).abs() < 1e-12);
    // No bin with two lines: no variance to estimate.
    v[30] = vec![8.0];
    let refs: Vec<&[f64]> = v.iter().map(Vec::as_slice).collect();
    assert_eq!(streak_light::pooled_variance(&refs, 30, 6), 0.0);
    // With ten lines or more the trim's winsorized spread: 1..=9 and a
    // blend of 100, one trimmed off each end, winsorized to
    // [2, 2, 3, …, 9, 9] (mean 5.5, squares 66.5), over (1 − 0.2)².
    let mut blend: Vec<f64> = (1..=9).map(f64::from).collect();
    blend.push(100.0);
    let spread = streak_light::trimmed_mean_spread(&blend);
    assert!((spread - 66.5 / 0.64).abs() < 1e-9, "{spread}");
    // Nothing trimmed below ten: the plain squares ([1, 2, 6]: 14).
    assert!((streak_light::trimmed_mean_spread(&[1.0, 2.0, 6.0]) - 14.0).abs() < 1e-12);
    // The correction: 1 − var / B², within [0.5, 1].
    assert!((streak_light::ratio_correction(10.0, 4.0) - 0.96).abs() < 1e-12);
    assert_eq!(streak_light::ratio_correction(1.0, 4.0), 0.5);
    assert_eq!(streak_light::ratio_correction(3.0, 0.0), 1.0);
}

#[test]
fn the_ratio_correction_undoes_the_inflation_of_few_lines() {
    // 21 bins of equal flow (light 10, brightness 1 everywhere): the middle
    // bins hold 3 lines each, the three at each edge 2 each, all
    // of brightness 1 ± 0.5 (normal), as a few exposures give. Over 4000 draws the plain light / B̂
    // inflates the edges' mean share (E[1 / B̂] > 1 / E[B̂], B̂ noisier where
    // the one-sided pool has few lines: +2.0 % here); the corrected shares
    // must remove at least half of it (they leave −0.7 %: the expansion
    // is to second order only).
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2026);
    let noise = Normal::new(1.0, 0.5).unwrap();
    let (lo, hi) = (20usize, 40usize);
    let edge = |b: usize| b < lo + 3 || b > hi - 3;
    let (mut plain_edge, mut corrected_edge, draws) = (0.0, 0.0, 4000);
    for _ in 0..draws {
        let mut values: Vec<Vec<f64>> = vec![Vec::new(); 72];
        for (b, v) in values.iter_mut().enumerate().take(hi + 1).skip(lo) {
            let n = if edge(b) { 2 } else { 3 };
            *v = (0..n).map(|_| noise.sample(&mut rng)).collect();
            v.sort_by(f64::total_cmp);
        }
        let refs: Vec<&[f64]> = values.iter().map(Vec::as_slice).collect();
        let light: Vec<f64> = (0..72)
            .map(|b| if (lo..=hi).contains(&b) { 10.0 } else { 0.0 })
            .collect();
        let corrected = literal_shares(&light, &values);
        // The plain ratio, by hand: light over the pooled brightness.
        let raw: Vec<f64> = (0..72)
            .map(
                |b| match streak_light::pooled_brightness(&refs, b, streak_light::POOL_BINS) {
                    Some(m) if m > 0.0 && light[b] > 0.0 => light[b] / m,
                    _ => 0.0,
                },
            )
            .collect();
        let total: f64 = raw.iter().sum();
        for b in (lo..=hi).filter(|&b| edge(b)) {
            plain_edge += raw[b] / total / 6.0;
            corrected_edge += corrected[b] / 6.0;
        }
    }
    let truth = 1.0 / 21.0;
    let plain = plain_edge / draws as f64 / truth - 1.0;
    let corrected = corrected_edge / draws as f64 / truth - 1.0;
    assert!(plain > 0.02, "plain inflation {plain}");
    assert!(
        corrected.abs() < plain / 2.0,
        "corrected {corrected}, plain {plain}"
    );
}

/// Every estimator bins an angle by one rule: round the circle, the bin's
/// lower edge inclusive, what rounding puts past 360° in the last bin.
#[test]
fn an_angle_falls_in_one_bin_round_the_circle() {
    assert_eq!(bin_of_deg(0.0, 5.0, 72), 0);
    assert_eq!(bin_of_deg(4.999, 5.0, 72), 0);
    assert_eq!(bin_of_deg(5.0, 5.0, 72), 1);
    assert_eq!(bin_of_deg(359.999, 5.0, 72), 71);
    assert_eq!(bin_of_deg(360.0, 5.0, 72), 0);
    assert_eq!(bin_of_deg(-0.5, 5.0, 72), 71);
    assert_eq!(bin_of_deg(725.0, 5.0, 72), 1);
    // A line at 362.5° (written by hand, or a wrapped angle) is counted in
    // the first bin, where the pixels' mapping puts its light, not in the
    // last.
    let lines = [trajectory(362.5, 30.0, 20.0), trajectory(2.5, 30.0, 20.0)];
    let shares = count_shares(&lines, 5.0);
    assert_eq!(shares[0], 1.0);
}

#[test]
fn a_lines_brightness_does_not_depend_on_where_the_lens_puts_it() {
    // A strong barrel (k1 = −0.25) and a disc centre near the image's
    // corner, so the ring runs from the principal point (raw area per
    // ideal area 1.00) to the image's edge (0.84). The same granule (the
    // same light per second, the same speed) leaves in raw pixels a
    // Gaussian ridge of fixed σ whose light per unit raw length is its
    // light over its raw speed: per unit ideal length, over the ideal
    // speed times the lens's stretch along the line. Drawn so at both
    // places, the two lines' brightness is the same.
    let text = model::rig::EXAMPLE_RIG
        .replace(
            "dist = [-0.08, 0.01, 0.0, 0.0, 0.0]",
            "dist = [-0.25, 0.0, 0.0, 0.0, 0.0]",
        )
        .replace("center_px = [503.5, 508.5]", "center_px = [120.0, 130.0]");
    let rig = Rig::from_toml_str(&format!(
        "{text}\n[measurement]\nring_inner_px = 380.0\nring_width_px = 300.0\n"
    ))
    .unwrap();
    let lens = rig.lens();
    let frame = DiscFrame::new(lens.ideal_from_raw(rig.center_raw()), rig.disc.sense);
    let c = frame.center.0;
    let (sigma, light_per_s, v_h) = (1.1, 3000.0, 30.0);
    let mut img = GrayImage::filled(rig.image.width_px, rig.image.height_px, 10.0);
    // Two 60 px pieces across the ring at frame radius ~530, towards the
    // principal point and towards the bottom edge.
    let pieces = [0.785_f64, 1.42].map(|phi| {
        let (u, n) = (
            Vector2::new(phi.cos(), phi.sin()),
            Vector2::new(-phi.sin(), phi.cos()),
        );
        let mid = c + u * 530.0;
        [mid - n * 30.0, mid + n * 30.0]
    });
    let mut lines = Vec::new();
    let mut area = Vec::new();
    for [a, b] in pieces {
        let dir = (b - a).normalize();
        let mid = nalgebra::center(&a, &b);
        let raw = |p: Point2<f64>| lens.raw_from_ideal(IdealPixel(p)).0;
        let stretch = (raw(mid + dir * 0.01) - raw(mid - dir * 0.01)).norm() / 0.02;
        let amplitude = light_per_s / (v_h * stretch) / (sigma * std::f64::consts::TAU.sqrt());
        let pts: Vec<[f64; 2]> = (0..=120)
            .map(|i| {
                let q = raw(a + (b - a) * (i as f64 / 120.0));
                [q.x, q.y]
            })
            .collect();
        crate::synth::draw_polyline(&mut img, &pts, sigma, amplitude);
        let mut t = trajectory(200.0, 30.0, v_h);
        t.segment_ideal_px = [[a.x, a.y], [b.x, b.y]];
        lines.push(t);
        area.push(lens.raw_area_per_ideal(IdealPixel(mid)));
    }
    assert!(area[0] > 0.99 && area[1] < 0.87, "{area:?}");
    let bright: Vec<f64> = lines
        .iter()
        .map(|t| streak_light::line_brightness(&img, &rig, &frame, t).unwrap())
        .collect();
    // Light per unit ideal length (light per second over the ideal speed)
    // times the speed, v_h: the light per second, 3000, at both places.
    for b in &bright {
        assert!((b / light_per_s - 1.0).abs() < 0.01, "{bright:?} {area:?}");
    }
}

#[test]
fn a_blend_flagged_ambiguous_gives_no_brightness() {
    // Group A (around 100°): three isolated granules and three coincident
    // ones resolved as one line, which the profile flags ambiguous (a
    // blend: its light is three streaks'). Group B (around 220°): three
    // isolated granules. Even light, so the true shares are 6/9 and 3/9.
    // The blend's brightness kept (4 lines at 1, 1, 1, 3 streaks) would
    // read A as 6 / 1.5 = 4 streaks, 4/7; left out, A's lines read one
    // streak each and A holds 6.
    let rig = rig(Sense::Ccw);
    let mut img = GrayImage::filled(rig.image.width_px, rig.image.height_px, 10.0);
    let mut lines = Vec::new();
    for centre in [100.0, 220.0] {
        for d in [-12.5, -7.5, 7.5] {
            let th = centre + d;
            streak(&mut img, &rig, th, 30.0, 20.0, 1.0);
            let mut t = trajectory(th, 30.0, 20.0);
            t.segment_ideal_px = streak_ends(&rig, th, 30.0);
            lines.push(t);
        }
    }
    streak(&mut img, &rig, 100.0, 30.0, 20.0, 3.0);
    let mut blend = trajectory(100.0, 30.0, 20.0);
    blend.segment_ideal_px = streak_ends(&rig, 100.0, 30.0);
    blend.quality = crate::output::Quality::Ambiguous;
    lines.push(blend);
    add_noise(&mut img, 0.5, 13);
    let flow = angular_flow(&img, None, &rig, &lines, 5.0).unwrap();
    assert_eq!(flow.bins.iter().map(|b| b.bright_lines).sum::<usize>(), 6);
    let streak = flow.streak_light_shares();
    let a = streak[16..23].iter().sum::<f64>();
    let b = streak[40..47].iter().sum::<f64>();
    assert!((a - 2.0 / 3.0).abs() < 0.03, "{a} {b}");
    assert!((a + b - 1.0).abs() < 1e-9, "{a} {b}");
    // An exposure whose lines are all ambiguous (a low-resolution image,
    // where the profile cannot judge them) takes every line's brightness,
    // the blend's too: A reads 6 / 1.5 = 4 streaks against B's 3.
    let mut unjudged = lines.clone();
    for t in &mut unjudged {
        t.quality = crate::output::Quality::Ambiguous;
    }
    let flow = angular_flow(&img, None, &rig, &unjudged, 5.0).unwrap();
    assert_eq!(flow.bins.iter().map(|b| b.bright_lines).sum::<usize>(), 7);
    let a = flow.streak_light_shares()[16..23].iter().sum::<f64>();
    assert!((a - 4.0 / 7.0).abs() < 0.03, "{a}");
}

#[test]
fn the_background_between_streaks_is_the_grounds_level() {
    // A sector of whole-level pixel values: the ground at 13.62 levels with
    // noise 0.6 (the dark ground's), rounded, and streak pixels spread over
    // 16–120 levels, at lit fractions 0, 0.3 and 0.75. The image's noise
    // figure is 1.05 (its brighter parts'). The ground's level is 13.62
    // whatever the streaks (rounding keeps the mean of a Gaussian of σ 0.6
    // within 0.001); the quantile's level, the 10 % point plus 1.28 times
    // the image's noise, stands 0.6 level above it even without streaks.
    use rand::{RngExt, SeedableRng};
    use rand_distr::{Distribution, Normal};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2027);
    let ground: Normal<f64> = Normal::new(13.62, 0.6).unwrap();
    for (lit, tol) in [(0.0, 0.1), (0.3, 0.1), (0.75, 0.2)] {
        let n = 20_000;
        let streaks = (lit * n as f64) as usize;
        let mut v: Vec<f64> = (0..n - streaks)
            .map(|_| ground.sample(&mut rng).round())
            .collect();
        v.extend((0..streaks).map(|_| rng.random_range(16.0..120.0_f64).round()));
        v.sort_by(f64::total_cmp);
        let level = streak_light::background_mode(&v, 1.05);
        assert!((level - 13.62).abs() < tol, "lit {lit}: {level}");
        if lit == 0.0 {
            let quantile = crossings::between_streaks_level(&v, 1.05);
            assert!(quantile - 13.62 > 0.5, "{quantile}");
        }
    }
    // Quarter-levels (an image less the mean of four reference frames)
    // and a noiseless 16-bit sensor's values in thousands of levels.
    let v: Vec<f64> = {
        let mut v: Vec<f64> = (0..20_000)
            .map(|_| (4.0 * ground.sample(&mut rng)).round() / 4.0 - 13.0)
            .collect();
        v.sort_by(f64::total_cmp);
        v
    };
    let level = streak_light::background_mode(&v, 1.3);
    assert!((level - 0.62).abs() < 0.05, "{level}");
    // Most of these are streaks, up to 43 000: the histogram's 4096 bins
    // then span 10.5 levels each, and the mode is the ground's within one.
    let mut v: Vec<f64> = (0..20_000)
        .map(|i| match i % 5 {
            0 | 1 => 3500.0,
            _ => 3520.0 + (i % 997) as f64 * 40.0,
        })
        .collect();
    v.sort_by(f64::total_cmp);
    let level = streak_light::background_mode(&v, 0.0);
    assert!((level - 3500.0).abs() < 10.5, "{level}");
}

#[test]
fn a_ring_point_maps_back_to_the_vane_angle_of_its_streak() {
    // θ_out rising 1.5° per 5° bin (20° at 100°), the bins' shapes at their
    // centres: between the centres it is linear, so the interpolated
    // outlet angle is the streak's own and every point of every streak,
    // near a bin's edge or not, maps back to its vane angle exactly. With
    // one bin's outlet angle for all its pixels the points near the bins'
    // edges were off by up to 0.5° at 600 px.
    let theta_out = |vane_deg: f64| (20.0 + 0.3 * (vane_deg - 100.0)).to_radians();
    let n = bin_count(5.0);
    let shapes: Vec<BinShape> = (0..n)
        .map(|b| BinShape {
            theta_out_im: theta_out(5.0 * b as f64 + 2.5),
            v_h: 30.0,
        })
        .collect();
    let r_v = 370.0;
    let table = AlongTable::new(r_v, (400.0, 600.0), &shapes);
    for sense in [Sense::Ccw, Sense::Cw] {
        for k in 0..163 {
            let vane_deg = 100.0 + 0.37 * k as f64;
            let o = theta_out(vane_deg);
            for r in [400.0, 500.0, 600.0] {
                // Along the streak from (R, vane angle): r² = R² + s² + 2Rs sin θ_o,
                // turned by atan2(s cos θ_o, R + s sin θ_o) past the vane.
                let s_along = -r_v * o.sin() + (r * r - (r_v * o.cos()).powi(2)).sqrt();
                let turned = (s_along * o.cos()).atan2(r_v + s_along * o.sin());
                let phi = sense.mirror_angle(vane_deg.to_radians()) + turned;
                let (theta, shape, cos_a) = streak_through(&shapes, &table, (phi, r), sense, 5.0);
                let back = sense.mirror_angle(theta).to_degrees();
                assert!(
                    (back - vane_deg).abs() < 1e-3,
                    "{sense:?} {vane_deg}° at {r} px: {back}°"
                );
                assert!((shape.theta_out_im - o).abs() < 1e-5);
                assert!((cos_a - (s_along + r_v * o.sin()) / r).abs() < 1e-5);
            }
        }
    }
}

#[test]
fn the_bins_shape_is_linear_between_their_centres_round_the_circle() {
    let shape = |t: f64, v: f64| BinShape {
        theta_out_im: t,
        v_h: v,
    };
    let mut shapes = vec![shape(0.0, 0.0); 72];
    shapes[0] = shape(0.2, 20.0); // centre 2.5°
    shapes[1] = shape(0.4, 30.0); // centre 7.5°
    shapes[71] = shape(0.6, 40.0); // centre 357.5°
    let at = |deg: f64| {
        let s = shape_at(&shapes, deg, 5.0);
        (s.theta_out_im, s.v_h)
    };
    let close =
        |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-9;
    assert!(close(at(2.5), (0.2, 20.0)));
    assert!(close(at(5.0), (0.3, 25.0)));
    assert!(close(at(6.25), (0.35, 27.5)));
    // Across 0°: halfway between 357.5° and 2.5°.
    assert!(close(at(0.0), (0.4, 30.0)));
    assert!(close(at(360.0), (0.4, 30.0)));
    assert!(close(at(358.75), (0.5, 35.0)));
}

#[test]
fn the_bins_shape_wraps_angles_below_zero_and_past_a_turn() {
    let shapes: Vec<BinShape> = (0..72)
        .map(|b| BinShape {
            theta_out_im: 0.01 * b as f64,
            v_h: b as f64,
        })
        .collect();
    for deg in [0.0, 1.25, 3.0, 181.0, 357.5, 359.9] {
        let s = shape_at(&shapes, deg, 5.0);
        for turned in [deg - 360.0, deg + 360.0, deg + 720.0] {
            let t = shape_at(&shapes, turned, 5.0);
            assert!((t.theta_out_im - s.theta_out_im).abs() < 1e-9, "{turned}°");
            assert!((t.v_h - s.v_h).abs() < 1e-7, "{turned}°");
        }
    }
}

#[test]
fn the_along_table_interpolates_the_streak_geometry() {
    // The paper's rig: vane circle 369 px, the default ring 1.05 R + 300 px,
    // outlet angles of 5–35° measured in the bins. Against the closed form
    // of a streak from the vane circle, written out again.
    let r_v = 369.3;
    let ring = (1.05 * r_v, 1.05 * r_v + 300.0);
    let shapes: Vec<BinShape> = (0..72)
        .map(|b| BinShape {
            theta_out_im: (5.0 + 30.0 * (b as f64 / 71.0)).to_radians(),
            v_h: 30.0,
        })
        .collect();
    let table = AlongTable::new(r_v, ring, &shapes);
    let mut worst: f64 = 0.0;
    for i in 0..97 {
        let r = ring.0 + (ring.1 - ring.0) * (i as f64 + 0.37) / 97.0;
        for j in 0..61 {
            let o = (5.0 + 30.0 * (j as f64 + 0.29) / 61.0).to_radians();
            let s = -r_v * o.sin() + (r * r - (r_v * o.cos()).powi(2)).sqrt();
            let exact = (s * o.cos()).atan2(r_v + s * o.sin());
            worst = worst.max((table.delta(table.radius(r), o).0 - exact).abs());
        }
    }
    assert!(worst < 1e-6, "worst {worst} rad");
}

/// The vane angle of the streak through `(phi, r)` by bisection on the
/// closed form (`along`, no table, no Newton): a plain reference for
/// [`streak_through`]. δ lies in [0, π) for outlet angles within ±90°, so
/// the root lies in (φ − π, φ].
fn streak_through_by_bisection(
    shapes: &[BinShape],
    r_v: f64,
    (phi, r): (f64, f64),
    sense: Sense,
) -> f64 {
    let f = |t: f64| {
        let o = shape_at(shapes, sense.mirror_angle(t).to_degrees(), 5.0).theta_out_im;
        t + along(r_v, o, r).0 - phi
    };
    let (mut lo, mut hi) = (phi - std::f64::consts::PI, phi);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if f(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]

    /// Bins' outlet angles of 10–35° with a slow swing and a jitter of up
    /// to ±0.5° bin to bin, anywhere in the paper's ring: the table and
    /// Newton rounds land on the bisection's answer.
    #[test]
    fn the_pixel_map_agrees_with_a_plain_bisection(
        base in 10.0f64..35.0, swing in 0.0f64..8.0, phase in 0.0f64..6.3,
        jitter in proptest::collection::vec(-0.5f64..0.5, 72),
        points in proptest::collection::vec((0.0f64..1.0, -std::f64::consts::PI..std::f64::consts::PI), 32),
        cw in proptest::bool::ANY,
    ) {
        let sense = if cw { Sense::Cw } else { Sense::Ccw };
        let shapes: Vec<BinShape> = (0..72)
            .map(|b| BinShape {
                theta_out_im: (base
                    + swing * (b as f64 * std::f64::consts::TAU / 72.0 + phase).sin()
                    + jitter[b])
                    .to_radians(),
                v_h: 30.0,
            })
            .collect();
        let r_v = 369.3;
        let ring = (1.05 * r_v, 1.05 * r_v + 300.0);
        let table = AlongTable::new(r_v, ring, &shapes);
        for (u, phi) in points {
            let r = ring.0 + u * (ring.1 - ring.0);
            let (theta, shape, cos_a) =
                streak_through(&shapes, &table, (phi, r), sense, 5.0);
            let want = streak_through_by_bisection(&shapes, r_v, (phi, r), sense);
            proptest::prop_assert!((theta - want).abs() < 1e-6, "{theta} against {want}");
            let o = shape_at(&shapes, sense.mirror_angle(want).to_degrees(), 5.0).theta_out_im;
            proptest::prop_assert!((shape.theta_out_im - o).abs() < 1e-6);
            proptest::prop_assert!((cos_a - along(r_v, o, r).1).abs() < 1e-6);
        }
    }
}
