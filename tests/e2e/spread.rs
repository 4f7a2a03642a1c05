//! End-to-end tests of `spreadcam spread`: from a rendered image, and from
//! a `measure` output directory, to the tray-test files.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::small_scenario;

fn spreadcam(args: &[&dyn AsRef<std::ffi::OsStr>]) -> Output {
    spreadcam_in(Path::new("."), args)
}

/// `spreadcam` run from `cwd`, so that inputs can be named bare.
fn spreadcam_in(cwd: &Path, args: &[&dyn AsRef<std::ffi::OsStr>]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_spreadcam"));
    c.current_dir(cwd);
    for a in args {
        c.arg(a);
    }
    c.output().unwrap()
}

/// A refusal: exit code 1 and `message` on stderr.
fn assert_refused(o: &Output, message: &str) {
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains(message), "{e}");
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

const SPREAD: &str = "mass_flow_kg_per_s = 0.15\nworking_widths_m = [12, 18, 24]\n[material]\npreset = \"kcl\"\n[field]\ndiscs = 2\ndisc_spacing_m = 1.0\n[flight]\nsize_nodes = 4\n";

/// The single pass holds ṁ_total / v per metre of travel, less what the
/// report says landed off the row.
fn check_outputs(out: &Path) {
    for f in [
        "pattern.csv",
        "cv.csv",
        "flow.csv",
        "spread.json",
        "pattern.svg",
        "cv.svg",
        "flow.svg",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let pattern = std::fs::read_to_string(out.join("pattern.csv")).unwrap();
    let mut rows = pattern.lines();
    assert_eq!(
        rows.next().unwrap(),
        "y_center_m,rate_disc1_kg_per_ha,rate_disc2_kg_per_ha,rate_total_kg_per_ha"
    );
    let total_kg_per_m: f64 = rows
        .map(|r| r.split(',').nth(3).unwrap().parse::<f64>().unwrap() * 1e-4 * 0.5)
        .sum();
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("spread.json")).unwrap()).unwrap();
    let lost: Vec<f64> = report["discs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d["lost_share"].as_f64().unwrap())
        .collect();
    assert_eq!(lost.len(), 2);
    let expected = 0.15 / 3.33 * (2.0 - lost[0] - lost[1]);
    assert!(
        (total_kg_per_m - expected).abs() < 1e-5 * expected,
        "{total_kg_per_m} vs {expected}"
    );
    let cv = std::fs::read_to_string(out.join("cv.csv")).unwrap();
    assert_eq!(cv.lines().count(), 4);
    assert!(cv.starts_with("working_width_m,cv_racetrack_pct,cv_to_and_fro_pct\n"));
}

/// Two spread outputs hold the same total single pass, to the rounding of
/// the files in between (6 decimals, 7 digits of light).
fn assert_same_pattern(a: &Path, b: &Path) {
    let rates = |d: &Path| -> Vec<f64> {
        let text = std::fs::read_to_string(d.join("pattern.csv")).unwrap();
        text.lines()
            .skip(1)
            .map(|r| r.split(',').nth(3).unwrap().parse().unwrap())
            .collect()
    };
    let (x, y) = (rates(a), rates(b));
    assert_eq!(x.len(), y.len());
    let peak = x.iter().fold(0.0f64, |m, v| m.max(*v));
    assert!(peak > 0.0);
    for (p, q) in x.iter().zip(&y) {
        assert!((p - q).abs() <= 1e-5 * peak, "{p} vs {q}");
    }
}

/// `spreadcam spread INPUT --rig RIG --spread SPREAD --out OUT` and `extra`.
fn spread_cmd(
    input: &Path,
    rig: &Path,
    spread: &Path,
    out: &Path,
    extra: &[&dyn AsRef<std::ffi::OsStr>],
) -> Output {
    spread_cmd_in(Path::new("."), input, rig, spread, out, extra)
}

/// [`spread_cmd`] run from `cwd`, so that paths can be named bare.
fn spread_cmd_in(
    cwd: &Path,
    input: &Path,
    rig: &Path,
    spread: &Path,
    out: &Path,
    extra: &[&dyn AsRef<std::ffi::OsStr>],
) -> Output {
    let mut args: Vec<&dyn AsRef<std::ffi::OsStr>> = vec![
        &"spread",
        &input,
        &"--rig",
        &rig,
        &"--spread",
        &spread,
        &"--out",
        &out,
    ];
    args.extend_from_slice(extra);
    spreadcam_in(cwd, &args)
}

/// A small rendered exposure of the paper's concave case (rendered with
/// `extra` arguments) and SPREAD beside it.
struct Rendered {
    scenario: PathBuf,
    render: PathBuf,
    image: PathBuf,
    rig: PathBuf,
    spread: PathBuf,
}

fn rendered(dir: &Path, extra: &[&dyn AsRef<std::ffi::OsStr>]) -> Rendered {
    let scenario = small_scenario(dir, "paper-concave-kcl.toml", 320, &[]);
    let render = dir.join("render");
    let mut args: Vec<&dyn AsRef<std::ffi::OsStr>> = vec![&"render", &scenario, &"--out", &render];
    args.extend_from_slice(extra);
    ok(&spreadcam(&args));
    let spread = dir.join("spread.toml");
    std::fs::write(&spread, SPREAD).unwrap();
    Rendered {
        image: render.join("exposure-000.png"),
        rig: render.join("rig.toml"),
        scenario,
        render,
        spread,
    }
}

#[test]
fn spread_from_an_image_and_from_a_measure_directory() {
    let dir = tempfile::tempdir().unwrap();
    let Rendered {
        render,
        image,
        rig,
        spread,
        ..
    } = rendered(dir.path(), &[]);

    let out = dir.path().join("from-image");
    ok(&spread_cmd(&image, &rig, &spread, &out, &[]));
    check_outputs(&out);

    let measured = dir.path().join("measured");
    ok(&spreadcam(&[
        &"measure", &image, &"--rig", &rig, &"--out", &measured, &"--all",
    ]));
    let out2 = dir.path().join("from-dir");
    ok(&spread_cmd(&measured, &rig, &spread, &out2, &[]));
    check_outputs(&out2);
    // The same lines (`--all`: spread keeps the ambiguous ones too) and the
    // same light give the same pattern.
    assert_same_pattern(&out, &out2);

    // An --out that is the directory of an input named bare (from inside
    // it) would replace the input: refused by name, the set left whole.
    // The rig is a copy outside the set, so that only the input's
    // directory is the --out's.
    let rig_copy = dir.path().join("rig-copy.toml");
    std::fs::copy(&rig, &rig_copy).unwrap();
    let bad = spread_cmd_in(
        &render,
        Path::new("exposure-000.png"),
        &rig_copy,
        &spread,
        Path::new("."),
        &[],
    );
    assert_refused(&bad, "is the directory of an input");
    assert!(image.is_file() && render.join("truth.json").is_file());

    // A bad value names its field and fails.
    std::fs::write(&spread, SPREAD.replace("discs = 2", "discs = 3")).unwrap();
    let bad = spread_cmd(&image, &rig, &spread, &dir.path().join("bad"), &[]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("field.discs"));
}

#[test]
fn spread_and_measure_take_the_light_against_a_reference_frame() {
    let dir = tempfile::tempdir().unwrap();
    let Rendered {
        scenario,
        render,
        image,
        rig,
        spread,
    } = rendered(dir.path(), &[&"--reference-frames", &"2"]);
    let (ref0, ref1) = (
        render.join("reference-000.png"),
        render.join("reference-001.png"),
    );
    // Two frames of the same scene: the same ground, their own noise.
    let (a, b) = (
        image::open(&ref0).unwrap().to_luma16(),
        image::open(&ref1).unwrap().to_luma16(),
    );
    assert_eq!(a.dimensions(), b.dimensions());
    assert_ne!(a.as_raw(), b.as_raw());
    // More frames than validate's bound are refused by name.
    let bad = spreadcam(&[
        &"render",
        &scenario,
        &"--out",
        &dir.path().join("too-many"),
        &"--reference-frames",
        &"65",
    ]);
    assert!(!bad.status.success());
    let e = String::from_utf8_lossy(&bad.stderr);
    assert!(
        e.contains("--reference-frames = 65") && e.contains("0 to 64"),
        "{e}"
    );

    let out = dir.path().join("from-image");
    ok(&spread_cmd(
        &image,
        &rig,
        &spread,
        &out,
        &[&"--background", &ref0, &"--background", &ref1],
    ));
    check_outputs(&out);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("spread.json")).unwrap()).unwrap();
    assert_eq!(report["inputs"]["background_frames"], 2);

    // measure with the same frames writes the same light to flow.csv, so
    // spread from its directory predicts the same pattern.
    let measured = dir.path().join("measured");
    ok(&spreadcam(&[
        &"measure",
        &image,
        &"--rig",
        &rig,
        &"--out",
        &measured,
        &"--all",
        &"--background",
        &ref0,
        &"--background",
        &ref1,
    ]));
    let out2 = dir.path().join("from-dir");
    ok(&spread_cmd(&measured, &rig, &spread, &out2, &[]));
    assert_same_pattern(&out, &out2);

    // A frame of another size, and a frame for measure directories (whose
    // flow.csv is already measured), are refused by name.
    let small = dir.path().join("small.png");
    image::GrayImage::new(8, 8).save(&small).unwrap();
    let bad = spread_cmd(
        &image,
        &rig,
        &spread,
        &dir.path().join("bad"),
        &[&"--background", &small],
    );
    assert!(!bad.status.success());
    let e = String::from_utf8_lossy(&bad.stderr);
    assert!(e.contains("--background") && e.contains("small.png"), "{e}");
    let bad = spread_cmd(
        &measured,
        &rig,
        &spread,
        &dir.path().join("bad2"),
        &[&"--background", &ref0],
    );
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--background"));

    // Nor may --out be the directory of a background frame named bare:
    // the image and the rig are copies outside the set.
    let (image_copy, rig_copy) = (dir.path().join("image.png"), dir.path().join("rig.toml"));
    std::fs::copy(&image, &image_copy).unwrap();
    std::fs::copy(&rig, &rig_copy).unwrap();
    let bad = spread_cmd_in(
        &render,
        &image_copy,
        &rig_copy,
        &spread,
        Path::new("."),
        &[&"--background", &"reference-000.png"],
    );
    assert_refused(&bad, "is the directory of the background");
    assert!(ref0.is_file() && render.join("truth.json").is_file());
}

/// `spread --bootstrap`: two copies of one image make every draw the whole
/// set, so each width's quantiles are the prediction's own CV; the draws
/// are seeded (the same bytes at 1 and 2 threads); bad counts, and a
/// single input, are refused by name before anything is measured.
#[test]
fn spread_bootstraps_over_its_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let Rendered {
        image, rig, spread, ..
    } = rendered(dir.path(), &[]);
    let run = |out: &Path, threads: &str, replicates: &str| {
        Command::new(env!("CARGO_BIN_EXE_spreadcam"))
            .env("RAYON_NUM_THREADS", threads)
            .args([&"spread" as &dyn AsRef<std::ffi::OsStr>, &image, &image])
            .args([
                &"--rig" as &dyn AsRef<std::ffi::OsStr>,
                &rig,
                &"--spread",
                &spread,
            ])
            .args([
                &"--out" as &dyn AsRef<std::ffi::OsStr>,
                &out,
                &"--bootstrap",
                &replicates,
            ])
            .output()
            .unwrap()
    };
    let out = dir.path().join("boot");
    ok(&run(&out, "2", "5"));
    check_outputs(&out);
    let cv = std::fs::read_to_string(out.join("cv.csv")).unwrap();
    let boot = std::fs::read_to_string(out.join("bootstrap.csv")).unwrap();
    let mut rows = boot.lines();
    assert_eq!(
        rows.next().unwrap(),
        "working_width_m,cv_racetrack_p05_pct,cv_racetrack_p50_pct,cv_racetrack_p95_pct,\
         cv_to_and_fro_p05_pct,cv_to_and_fro_p50_pct,cv_to_and_fro_p95_pct"
    );
    let mut widths = 0;
    for (b, c) in rows.zip(cv.lines().skip(1)) {
        let b: Vec<f64> = b.split(',').map(|x| x.parse().unwrap()).collect();
        let c: Vec<f64> = c.split(',').map(|x| x.parse().unwrap()).collect();
        assert_eq!(b[0], c[0]);
        for (q, truth) in [(&b[1..4], c[1]), (&b[4..7], c[2])] {
            for v in q {
                assert!((v - truth).abs() < 1e-3, "{v} vs {truth}");
            }
        }
        widths += 1;
    }
    assert_eq!(widths, 3);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("spread.json")).unwrap()).unwrap();
    let b = &report["bootstrap"];
    assert_eq!(b["replicates"], 5);
    assert_eq!(b["exposures"], 2);
    assert_eq!(b["failed"], 0);
    assert_eq!(b["cv"].as_array().unwrap().len(), 3);

    let one = dir.path().join("boot-1");
    ok(&run(&one, "1", "5"));
    assert_eq!(
        std::fs::read(out.join("bootstrap.csv")).unwrap(),
        std::fs::read(one.join("bootstrap.csv")).unwrap()
    );

    let bad = run(&dir.path().join("bad"), "2", "1001");
    assert_refused(&bad, "--bootstrap: 1001 replicates; allowed 0 to 1000");
    // One input has nothing to draw from; it is refused before anything
    // is measured, so an input that is no image is not even read.
    let junk = dir.path().join("not-an-image.png");
    std::fs::write(&junk, "not a PNG").unwrap();
    for (input, name) in [(&image, "single"), (&junk, "early")] {
        let out = dir.path().join(name);
        let o = spread_cmd(input, &rig, &spread, &out, &[&"--bootstrap", &"3"]);
        assert_refused(
            &o,
            "--bootstrap: 1 input; at least 2 exposures to draw from",
        );
        assert!(!out.join("spread.json").exists());
    }
}
