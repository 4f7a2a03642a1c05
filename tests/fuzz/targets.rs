//! The fuzz targets. Each input either gives a result whose numbers are
//! finite or an error naming what is wrong.

use model::rig::{EXAMPLE_RIG, Rig};
use pipeline::{GrayImage, MeasureOptions, Measurement};
use sim::scenario::Scenario;
use toml::Table;

use crate::inputs::{Rng, key_names, mutate_image, mutate_text, mutate_toml};

pub const NAMES: [&str; 7] = [
    "scenario", "rig", "image", "measure", "spread", "pose", "files",
];

/// The shipped scenarios: the seeds of the scenario mutations (with
/// `[field]` and `[trays]`, and with a tilted camera and `[markers]`).
const SCENARIOS: [&str; 7] = [
    include_str!("../../scenarios/paper-concave-kcl.toml"),
    include_str!("../../scenarios/flat-plastic-spheres.toml"),
    include_str!("../../scenarios/rope-concave.toml"),
    include_str!("../../scenarios/rope-steep.toml"),
    include_str!("../../scenarios/impact-screen-kcl.toml"),
    include_str!("../../scenarios/paper-concave-field.toml"),
    include_str!("../../scenarios/tilted-flat.toml"),
];

/// The seeds of the `files` target: an OpenCV calibration of the example
/// rig's camera with its disc TOML (the end-to-end tests'), and the
/// calibration sample's own layout in JSON (the parser's unit tests').
const CALIB_YML: &str = include_str!("../data/example-calib.yml");
const CALIB_JSON: &str = include_str!("../data/opencv-sample.json");
const DISC_TOML: &str = include_str!("../data/example-disc.toml");

/// The shipped SPREAD files: the seeds of the `spread` mutations.
const SPREADS: [&str; 2] = [
    include_str!("../../scenarios/spread-paper.toml"),
    include_str!("../../scenarios/spread-paper-field.toml"),
];

/// Per-target state kept across inputs (parsed seeds, a scratch directory).
pub struct Context {
    target: String,
    scenarios: Vec<Table>,
    spreads: Vec<Table>,
    rig: Table,
    dir: std::path::PathBuf,
}

impl Context {
    pub fn new(target: &str) -> Context {
        let dir =
            std::env::temp_dir().join(format!("spreadcam-fuzz-{}-{target}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("a scratch directory");
        Context {
            target: target.into(),
            scenarios: SCENARIOS
                .iter()
                .map(|s| s.parse().expect("shipped scenario"))
                .collect(),
            spreads: SPREADS
                .iter()
                .map(|s| s.parse().expect("shipped SPREAD file"))
                .collect(),
            rig: EXAMPLE_RIG.parse().expect("example rig"),
            dir,
        }
    }

    /// Seconds one input may take: the bound for any command on an
    /// accepted input.
    pub fn time_limit_s(&self) -> f64 {
        60.0
    }

    /// Runs input `k`: `Ok(true)` when the input was accepted (and its
    /// result checked), `Ok(false)` when it was refused with a good error.
    pub fn run_one(&mut self, seed: u64, k: u64) -> Result<bool, String> {
        let mut rng = Rng::for_input(seed, k);
        match self.target.as_str() {
            "scenario" => self.scenario(&mut rng),
            "rig" => self.rig(&mut rng),
            "image" => self.image(&mut rng),
            "measure" => measure_random(&mut rng),
            "spread" => self.spread(&mut rng),
            "pose" => pose_random(&mut rng),
            "files" => self.files(&mut rng),
            other => Err(format!("unknown target {other}")),
        }
    }

    fn scenario(&mut self, rng: &mut Rng) -> Result<bool, String> {
        let base = rng.pick(&self.scenarios).clone();
        let (text, names) = mutate_toml(&base, rng);
        dump(&text);
        let s = match Scenario::from_toml_str(&text) {
            Ok(s) => s,
            Err(e) => return names_a_field(&e.to_string(), &names, &text).map(|()| false),
        };
        // A scenario that validates always renders: its rig validates, and
        // the granules of its window can be simulated (and, for some, the
        // exposure rendered) within the memory cap and the time limit.
        let rig = sim::render::rig_for(&s)
            .map_err(|e| format!("accepted scenario has no rig: {e}\n{text}"))?;
        rig.validate()
            .map_err(|e| format!("accepted scenario's rig is invalid: {e}\n{text}"))?;
        if rng.chance(0.2) {
            let window = sim::physics::TimeWindow::exposure(&s);
            if let Ok(sim) = sim::physics::simulate(&s, window) {
                for g in &sim.granules {
                    let t = &g.truth;
                    if !(t.speed.is_finite() && t.theta_out_deg.is_finite()) {
                        return Err(format!("non-finite truth {t:?}\n{text}"));
                    }
                }
            }
        }
        if (s.field.is_some() || s.trays.is_some()) && rng.chance(0.2) {
            throw_to_trays(&s, rng.next_u64()).map_err(|e| format!("{e}\n{text}"))?;
        }
        if rng.chance(0.02)
            && let Err(e) = sim::render::render_exposure(&s, 0)
            && e.to_string().trim().is_empty()
        {
            return Err(format!("render failed with an empty message\n{text}"));
        }
        Ok(true)
    }

    /// A mutated SPREAD file: refused naming a field, or resolved and
    /// flown (a few random outlet states) to a pattern and its CV curve
    /// whose numbers are finite.
    fn spread(&mut self, rng: &mut Rng) -> Result<bool, String> {
        let base = rng.pick(&self.spreads).clone();
        let (text, names) = mutate_toml(&base, rng);
        dump(&text);
        let cfg = match spread::config::SpreadConfig::from_toml(&text).and_then(|c| c.resolve()) {
            Ok(c) => c,
            Err(e) => return names_a_field(&e.to_string(), &names, &text).map(|()| false),
        };
        let states: Vec<spread::predict::OutletState> = (0..1 + rng.below(30))
            .map(|_| {
                let (th, speed) = (rng.uniform(0.0, 6.3), rng.uniform(0.0, 60.0));
                let lift = rng.uniform(-0.3, 0.5);
                spread::predict::OutletState {
                    point_m: nalgebra::Point3::new(0.3 * th.cos(), 0.3 * th.sin(), 0.0),
                    velocity_m_s: nalgebra::Vector3::new(
                        speed * (th + 0.5).cos(),
                        speed * (th + 0.5).sin(),
                        speed * lift,
                    ),
                    weight: rng.uniform(0.0, 2.0),
                }
            })
            .collect();
        let p = spread::predict::predict(&states, &cfg);
        let rates = p.per_disc.iter().chain([&p.total]);
        if rates
            .flat_map(|q| q.rate_kg_per_m2.iter())
            .chain(&p.lost_share)
            .any(|x| !x.is_finite())
        {
            return Err(format!("a prediction with non-finite rates\n{text}"));
        }
        match spread::overlap::cv_curve(&p.total, &cfg.widths_m) {
            Ok(curve) => {
                let bad = curve.iter().any(|c| {
                    [c.cv_racetrack_pct, c.cv_to_and_fro_pct]
                        .iter()
                        .any(|v| v.is_some_and(|v| !v.is_finite()))
                });
                if bad {
                    return Err(format!("a CV curve with non-finite values\n{text}"));
                }
            }
            Err(e) => return names_a_field(&e.to_string(), &names, &text).map(|()| true),
        }
        Ok(true)
    }

    /// The binary on mutated files it parses by hand: `rig --opencv` on
    /// an OpenCV calibration (YAML or JSON) and its disc TOML, `pose` on a
    /// points CSV. It exits 0 having written its output, or 1 with a
    /// message and no output; never a panic or a signal.
    fn files(&mut self, rng: &mut Rng) -> Result<bool, String> {
        let out = self.dir.join("out.toml");
        let _ = std::fs::remove_file(&out);
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_spreadcam"));
        let described = if rng.chance(0.5) {
            let (name, sample) = if rng.chance(0.5) {
                ("calib.yml", CALIB_YML)
            } else {
                ("calib.json", CALIB_JSON)
            };
            let calib = mutate_text(sample, rng);
            let disc = if rng.chance(0.3) {
                mutate_toml(&DISC_TOML.parse().expect("the disc TOML"), rng).0
            } else {
                DISC_TOML.to_string()
            };
            let (c, d) = (self.dir.join(name), self.dir.join("disc.toml"));
            std::fs::write(&c, &calib).map_err(|e| e.to_string())?;
            std::fs::write(&d, &disc).map_err(|e| e.to_string())?;
            cmd.arg("rig").arg("--opencv").arg(&c).arg("--disc").arg(&d);
            format!("--- {name} ---\n{calib}\n--- disc.toml ---\n{disc}")
        } else {
            let points = mutate_text(&points_csv(rng)?, rng);
            let (p, r) = (self.dir.join("points.csv"), self.dir.join("rig.toml"));
            std::fs::write(&p, &points).map_err(|e| e.to_string())?;
            std::fs::write(&r, EXAMPLE_RIG).map_err(|e| e.to_string())?;
            cmd.arg("pose").arg(&p).arg("--rig").arg(&r);
            format!("--- points.csv ---\n{points}")
        };
        dump(&described);
        let o = cmd
            .arg("--out")
            .arg(&out)
            .output()
            .map_err(|e| format!("running spreadcam: {e}"))?;
        let stderr = String::from_utf8_lossy(&o.stderr);
        match o.status.code() {
            Some(0) => {
                Rig::load(&out)
                    .map_err(|e| format!("the written rig does not load: {e}\n{described}"))?;
                Ok(true)
            }
            Some(1) if !stderr.contains("panicked") && stderr.trim().len() > 7 => {
                if out.exists() {
                    Err(format!(
                        "an output was left beside the error {stderr}\n{described}"
                    ))
                } else {
                    Ok(false)
                }
            }
            _ => Err(format!("exit {:?}: {stderr}\n{described}", o.status)),
        }
    }

    fn rig(&mut self, rng: &mut Rng) -> Result<bool, String> {
        let (text, names) = mutate_toml(&self.rig, rng);
        let rig = match Rig::from_toml_str(&text) {
            Ok(r) => r,
            Err(e) => return names_a_field(&e.to_string(), &names, &text).map(|()| false),
        };
        // An accepted rig measures an image of its size without trouble
        // (images up to 4 Mpx; larger ones are the image target's business).
        let (w, h) = (rig.image.width_px, rig.image.height_px);
        if (w as u64) * (h as u64) <= 4_000_000 && rng.chance(0.25) {
            let mut img = GrayImage::filled(w, h, 100.0);
            pipeline::synth::add_noise(&mut img, 5.0, rng.next_u64());
            check_measurement(
                pipeline::measure(&img, &rig, &MeasureOptions::default()),
                &text,
            )?;
        }
        Ok(true)
    }

    fn image(&mut self, rng: &mut Rng) -> Result<bool, String> {
        let (w, h) = (1 + rng.below(48) as u32, 1 + rng.below(48) as u32);
        let mut bytes = encode_random(w, h, rng);
        let mutated = rng.chance(0.9);
        if mutated {
            mutate_image(&mut bytes, rng);
        }
        let path = self.dir.join("input.img");
        std::fs::write(&path, &bytes).map_err(|e| format!("writing the input: {e}"))?;
        if std::env::var_os("FUZZ_DUMP").is_some_and(|v| v == "1") {
            let copy = std::env::temp_dir().join("spreadcam-fuzz-image.img");
            eprintln!("--- input written to {} ---", copy.display());
            let _ = std::fs::write(copy, &bytes);
        }
        // Half the time as `measure` loads it: against the rig's size.
        let with_rig = rng.chance(0.5);
        let loaded = if with_rig {
            pipeline::load_image_for(&path, w, h)
        } else {
            pipeline::load_image(&path)
        };
        if !mutated && let Err(e) = &loaded {
            return Err(format!("a valid {w} × {h} image was refused: {e}"));
        }
        match loaded {
            Ok(img) if with_rig && (img.width, img.height) != (w, h) => Err(format!(
                "loaded {} × {} for a rig of {w} × {h}",
                img.width, img.height
            )),
            Ok(img) => {
                if img.data.len() != img.width as usize * img.height as usize {
                    return Err(format!(
                        "decoded {} values for {} × {}",
                        img.data.len(),
                        img.width,
                        img.height
                    ));
                }
                Ok(true)
            }
            Err(e) if e.to_string().trim().is_empty() => Err("an empty error message".into()),
            Err(_) => Ok(false),
        }
    }
}

impl Drop for Context {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// With `FUZZ_DUMP=1`, the input's text on stderr (to reproduce one input).
fn dump(text: &str) {
    if std::env::var_os("FUZZ_DUMP").is_some_and(|v| v == "1") {
        eprintln!("--- input ---\n{text}\n---");
    }
}

/// An error must name a field the input holds (a key of the file, or the
/// position and key that TOML's parser quotes).
fn names_a_field(message: &str, names: &[String], text: &str) -> Result<(), String> {
    if names.iter().any(|n| message.contains(n.as_str())) {
        Ok(())
    } else {
        Err(format!(
            "the error names no field of the input: {message:?}\n--- input ---\n{text}"
        ))
    }
}

/// A few granules of an accepted scenario with `[field]` or `[trays]`
/// thrown to the ground and binned in its trays: every landing and rate
/// finite, no more landings than granules thrown.
fn throw_to_trays(s: &Scenario, seed: u64) -> Result<(), String> {
    let field = s.field.unwrap_or_default();
    let trays = s.trays.unwrap_or_default();
    let t = match sim::field::throw(s, &field, 40, seed, &|_| {}) {
        Ok(t) => t,
        Err(e) if e.to_string().trim().is_empty() => return Err("an empty error message".into()),
        Err(_) => return Ok(()),
    };
    if t.landed.len() > 40 * field.disc_list().len() {
        return Err(format!("{} landings of 40 granules", t.landed.len()));
    }
    for l in &t.landed {
        let finite = l.mass_kg.is_finite()
            && l.landing_m.is_none_or(|p| p.iter().all(|x| x.is_finite()))
            && l.flight_time_s.is_none_or(f64::is_finite);
        if !finite {
            return Err(format!("a non-finite landing {l:?}"));
        }
    }
    let row = spread::trays::TrayRow::new(trays.size_m, trays.span_m)
        .map_err(|e| format!("accepted [trays] make no row: {e}"))?;
    for &disc in field.disc_list() {
        let p = validate::spread::disc_pattern(row, &t, disc, s.feed.mass_flow_kg_per_s);
        if p.rate_kg_per_m2.iter().any(|x| !x.is_finite()) {
            return Err("a tray pattern with non-finite rates".into());
        }
    }
    Ok(())
}

/// Where a camera `iso` (camera from disc) records disc point `p`.
fn project(
    lens: &model::camera::Lens,
    iso: &nalgebra::Isometry3<f64>,
    p: nalgebra::Point3<f64>,
) -> model::camera::RawPixel {
    let c = iso * p;
    lens.raw_from_normalized(model::camera::Normalized(nalgebra::Point2::new(
        c.x / c.z,
        c.y / c.z,
    )))
}

/// A points CSV of the marks a tilted camera 1 m above the disc sees.
fn points_csv(rng: &mut Rng) -> Result<String, String> {
    use nalgebra::Point3;
    let rig = Rig::from_toml_str(EXAMPLE_RIG).map_err(|e| format!("the example rig: {e}"))?;
    let lens = rig.lens();
    let mut pose = model::pose::Pose::nominal(Point3::new(-0.2, -0.4, 1.0));
    pose.rvec[0] += rng.uniform(-0.05, 0.05);
    let iso = pose.camera_from_disc();
    let mut out = String::from("x_m,y_m,z_m,u_px,v_px\n");
    for k in 0..6 + rng.below(4) {
        let a = k as f64 * 1.1;
        let p = Point3::new(
            0.5 * a.cos(),
            0.5 * a.sin(),
            if k % 3 == 0 { 0.05 } else { 0.0 },
        );
        let raw = project(&lens, &iso, p);
        out.push_str(&format!(
            "{},{},{},{:.3},{:.3}\n",
            p.x, p.y, p.z, raw.0.x, raw.0.y
        ));
    }
    Ok(out)
}

/// Marks seen by a random camera over the disc: the real geometry, then
/// degenerate sets (too few, repeated, collinear, behind the camera) and
/// non-finite or huge values. The pose solver returns a finite pose or an
/// error with a message, never a panic or a non-finite fit.
fn pose_random(rng: &mut Rng) -> Result<bool, String> {
    use model::pose::Pose;
    use nalgebra::Point3;
    let rig = Rig::from_toml_str(EXAMPLE_RIG).map_err(|e| format!("the example rig: {e}"))?;
    let lens = rig.lens();
    let centre = Point3::new(
        rng.uniform(-0.3, 0.3),
        rng.uniform(-0.3, 0.3),
        rng.uniform(0.3, 3.0),
    );
    let mut pose = Pose::nominal(centre);
    for k in 0..3 {
        pose.rvec[k] += rng.uniform(-0.2, 0.2);
    }
    let iso = pose.camera_from_disc();
    let n = rng.below(13);
    let collinear = rng.chance(0.1);
    let mut marks: Vec<pipeline::pose::Mark> = (0..n)
        .map(|i| {
            let p = if collinear {
                Point3::new(0.1 * i as f64, 0.05 * i as f64, 0.0)
            } else {
                let z = if rng.chance(0.5) {
                    0.0
                } else {
                    rng.uniform(-0.1, 0.1)
                };
                Point3::new(rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), z)
            };
            let raw = project(&lens, &iso, p);
            let noise = rng.uniform(0.0, 2.0);
            pipeline::pose::Mark::new(
                p.x,
                p.y,
                p.z,
                raw.0.x + rng.uniform(-noise, noise),
                raw.0.y + rng.uniform(-noise, noise),
            )
        })
        .collect();
    if n > 1 && rng.chance(0.1) {
        marks[1] = marks[0];
    }
    if n > 0 && rng.chance(0.2) {
        let i = rng.below(n);
        let v = *rng.pick(&[f64::NAN, f64::INFINITY, -1e300, 1e300, 0.0, -0.0]);
        match rng.below(5) {
            0 => marks[i].disc_m.x = v,
            1 => marks[i].disc_m.y = v,
            2 => marks[i].disc_m.z = v,
            3 => marks[i].raw.0.x = v,
            _ => marks[i].raw.0.y = v,
        }
    }
    match pipeline::pose::solve_pose(&lens, &marks) {
        Ok(fit) => {
            let finite = fit.pose.is_finite()
                && fit.rms_px.is_finite()
                && fit.max_px.is_finite()
                && fit.covariance.iter().all(|x| x.is_finite());
            if finite {
                Ok(true)
            } else {
                Err(format!("a non-finite pose fit from {marks:?}"))
            }
        }
        Err(e) if e.to_string().trim().is_empty() => Err("an empty error message".into()),
        Err(_) => Ok(false),
    }
}

/// A small image in one of the formats a user may bring: 8- or 16-bit gray
/// PNG or TIFF, 32-bit float gray TIFF, or RGB PNG.
fn encode_random(w: u32, h: u32, rng: &mut Rng) -> Vec<u8> {
    use image::{DynamicImage, ImageBuffer, ImageFormat, Luma, Rgb};
    let n = (w * h) as usize;
    let img = match rng.below(4) {
        0 => DynamicImage::ImageLuma8(ImageBuffer::<Luma<u8>, _>::from_fn(w, h, |_, _| {
            Luma([rng.next_u64() as u8])
        })),
        1 => DynamicImage::ImageLuma16(ImageBuffer::<Luma<u16>, _>::from_fn(w, h, |_, _| {
            Luma([rng.next_u64() as u16])
        })),
        2 => DynamicImage::ImageRgb8(ImageBuffer::<Rgb<u8>, _>::from_fn(w, h, |_, _| {
            Rgb([rng.next_u64() as u8, 7, 200])
        })),
        _ => {
            let v: Vec<f32> = (0..n).map(|_| rng.uniform(0.0, 1.0) as f32).collect();
            DynamicImage::ImageRgb32F(ImageBuffer::from_fn(w, h, |x, y| {
                let p = v[(y * w + x) as usize];
                Rgb([p, p, p])
            }))
        }
    };
    let format = if matches!(img, DynamicImage::ImageRgb32F(_)) || rng.chance(0.4) {
        ImageFormat::Tiff
    } else {
        ImageFormat::Png
    };
    let mut out = std::io::Cursor::new(Vec::new());
    let img = if format == ImageFormat::Png && matches!(img, DynamicImage::ImageRgb32F(_)) {
        DynamicImage::ImageLuma16(img.to_luma16())
    } else {
        img
    };
    img.write_to(&mut out, format)
        .expect("encoding a small image");
    out.into_inner()
}

/// A random small rig (every field within its documented range) and a
/// random image: noise, lines, extreme values, non-finite pixels.
fn measure_random(rng: &mut Rng) -> Result<bool, String> {
    let (w, h) = (16 + rng.below(145) as u32, 16 + rng.below(145) as u32);
    let f = rng.uniform(20.0, 400.0);
    let pitch = 9e-6;
    let text = format!(
        "[image]\nwidth_px = {w}\nheight_px = {h}\n\
         [camera]\nfx_px = {f}\nfy_px = {fy}\ncx_px = {cx}\ncy_px = {cy}\n\
         dist = [{k1}, {k2}, 0.0, 0.0, 0.0]\npixel_pitch_m = {pitch}\nfocal_length_m = {fl}\n\
         height_above_ejection_plane_m = {hgt}\n\
         [disc]\ncenter_px = [{au}, {av}]\nspeed_rpm = {rpm}\nsense = \"{sense}\"\n\
         vane_radius_m = {rv}\nvane_pitch_deg = {alpha}\ncone_angle_deg = {cone}\n",
        fy = f * rng.uniform(0.98, 1.02),
        cx = rng.uniform(0.0, w as f64),
        cy = rng.uniform(0.0, h as f64),
        k1 = rng.uniform(-0.3, 0.3),
        k2 = rng.uniform(-0.05, 0.05),
        fl = f * pitch,
        hgt = rng.uniform(0.05, 5.0),
        au = rng.uniform(-2.0 * w as f64, 3.0 * w as f64),
        av = rng.uniform(-2.0 * h as f64, 3.0 * h as f64),
        rpm = rng.uniform(1.0, 20_000.0),
        sense = if rng.chance(0.5) { "ccw" } else { "cw" },
        rv = rng.uniform(0.01, 5.0),
        alpha = rng.uniform(-60.0, 60.0),
        cone = rng.uniform(0.0, 44.9),
    );
    let rig = match Rig::from_toml_str(&text) {
        Ok(r) => r,
        // Ranges that depend on each other (the vane circle within the
        // image) are refused with a field name.
        Err(e) => {
            return names_a_field(&e.to_string(), &key_names(&text.parse().unwrap()), &text)
                .map(|()| false);
        }
    };
    let mut img = GrayImage::filled(w, h, rng.uniform(0.0, 1000.0) as f32);
    for _ in 0..rng.below(6) {
        let a = [rng.uniform(0.0, w as f64), rng.uniform(0.0, h as f64)];
        let b = [rng.uniform(0.0, w as f64), rng.uniform(0.0, h as f64)];
        pipeline::synth::draw_line(
            &mut img,
            a,
            b,
            rng.uniform(0.5, 3.0),
            rng.uniform(-500.0, 3000.0),
        );
    }
    if rng.chance(0.5) {
        pipeline::synth::add_noise(&mut img, rng.uniform(0.0, 50.0), rng.next_u64());
    }
    let special = rng.chance(0.2);
    if special {
        for _ in 0..1 + rng.below(4) {
            let i = rng.below(img.data.len());
            img.data[i] = *rng.pick(&[
                f32::NAN,
                f32::INFINITY,
                f32::NEG_INFINITY,
                1e30,
                -1e30,
                f32::MAX,
            ]);
        }
    }
    let result = pipeline::measure(&img, &rig, &MeasureOptions::default());
    let non_finite = img.data.iter().any(|v| !v.is_finite());
    if non_finite && result.is_ok() {
        return Err(format!(
            "an image with non-finite pixels was measured without an error\n{text}"
        ));
    }
    check_measurement(result, &text)
}

/// A measurement is an error with a message, or a result whose numbers are
/// all finite.
fn check_measurement(
    result: Result<Measurement, pipeline::Error>,
    text: &str,
) -> Result<bool, String> {
    let m = match result {
        Ok(m) => m,
        Err(e) if e.to_string().trim().is_empty() => return Err("an empty error message".into()),
        Err(_) => return Ok(false),
    };
    for t in &m.trajectories {
        let xs = [
            t.theta_vane_deg,
            t.theta_out_deg,
            t.omega_out_deg,
            t.v_r,
            t.v_t,
            t.v_k,
            t.speed,
            t.rho_px,
            t.theta_t_deg,
            t.rms_px,
        ];
        if xs.iter().any(|x| !x.is_finite()) {
            return Err(format!("a trajectory with non-finite values {t:?}\n{text}"));
        }
    }
    Ok(true)
}
