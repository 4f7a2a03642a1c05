//! End-to-end tests of `spreadcam validate`, `check`, `sweep` and `merge`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn spreadcam(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spreadcam"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn scenarios() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

/// The paper's KCl scenario on a 336 × 340 sensor with 27 µm pixels: the same
/// 1 × 1 m field at a ninth of the pixels, so the loop runs in a blink.
fn small_kcl(dir: &Path, extra: &str) -> PathBuf {
    let base = std::fs::read_to_string(scenarios().join("paper-concave-kcl.toml")).unwrap();
    let mut table: toml::Table = base.parse().unwrap();
    let cam = table
        .entry("camera")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        .as_table_mut()
        .unwrap();
    cam.insert("width_px".into(), 336.into());
    cam.insert("height_px".into(), 340.into());
    cam.insert("pixel_pitch_m".into(), 27e-6.into());
    let path = dir.join("small-kcl.toml");
    std::fs::write(
        &path,
        format!("{}\n{extra}", toml::to_string(&table).unwrap()),
    )
    .unwrap();
    path
}

#[test]
fn validate_writes_a_report_that_matches_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = small_kcl(dir.path(), "");
    let out = dir.path().join("report");
    let o = spreadcam(&[
        "validate".as_ref(),
        scenario.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--images".as_ref(),
        "2".as_ref(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "report.json",
        "report.md",
        "error_vs_vane.svg",
        "error_hist.svg",
        "overlay.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(r["images"], 2);
    assert_eq!(r["per_image"].as_array().unwrap().len(), 2);
    let matched = r["matched"].as_u64().unwrap();
    assert!(matched >= 5, "only {matched} matched");
    assert_eq!(r["pairs"].as_array().unwrap().len() as u64, matched);
    // Every pair's error is its measured value minus its true value.
    for p in r["pairs"].as_array().unwrap() {
        let e = p["theta_out_measured_deg"].as_f64().unwrap()
            - p["theta_out_true_deg"].as_f64().unwrap();
        assert!((e - p["theta_out_err_deg"].as_f64().unwrap()).abs() < 1e-9);
    }
    // The speeds are physical: the tip moves at ω r = 32.8 m/s.
    let v = r["mean_speed_true"].as_f64().unwrap();
    assert!((32.8..46.3).contains(&v), "{v}");
    assert!(r["errors"]["speed_pct"]["rms"].as_f64().unwrap() < 3.0);
}

/// `--first-image K` scores exposures K, K + 1, …: the same exposures,
/// truth, lines and errors as those indices in a run from 0 (exposures are
/// independent by index), and an index past the range is refused by name.
#[test]
fn validate_from_a_first_image_scores_those_exposures() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = small_kcl(dir.path(), "");
    let run = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut args: Vec<&std::ffi::OsStr> =
            vec!["validate".as_ref(), scenario.as_os_str(), "--out".as_ref()];
        args.push(out.as_os_str());
        args.extend(extra.iter().map(std::ffi::OsStr::new));
        let o = spreadcam(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_str::<serde_json::Value>(
            &std::fs::read_to_string(out.join("report.json")).unwrap(),
        )
        .unwrap()
    };
    let all = run("all", &["--images", "3"]);
    let last = run("last", &["--images", "1", "--first-image", "2"]);
    assert_eq!(last["images"], 1);
    let (a, b) = (&all["per_image"][2], &last["per_image"][0]);
    assert_eq!(b["index"], 2);
    for f in [
        "truth_streaks",
        "detectable",
        "detected",
        "trajectories",
        "matched",
        "false_detections",
        "duplicates",
    ] {
        assert_eq!(a[f], b[f], "{f}");
    }
    let of_2: Vec<&serde_json::Value> = all["pairs"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| p["exposure"] == 2)
        .collect();
    let pairs: Vec<&serde_json::Value> = last["pairs"].as_array().unwrap().iter().collect();
    assert!(!pairs.is_empty());
    assert_eq!(of_2, pairs);

    // A first image past the range, a bootstrap past its bound, or one
    // over one image: refused by name before anything renders.
    let refused: [(&[&str], &[&str]); 3] = [
        (
            &["--first-image", "1000000001"],
            &["first_image", "1000000000"],
        ),
        (
            &["--images", "2", "--bootstrap", "1001"],
            &["bootstrap = 1001"],
        ),
        (
            &["--images", "1", "--bootstrap", "5"],
            &["at least 2 images"],
        ),
    ];
    for (extra, messages) in refused {
        let bad = dir.path().join("bad");
        let mut args: Vec<&std::ffi::OsStr> =
            vec!["validate".as_ref(), scenario.as_os_str(), "--out".as_ref()];
        args.push(bad.as_os_str());
        args.extend(extra.iter().map(std::ffi::OsStr::new));
        let o = spreadcam(&args);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(messages.iter().all(|m| err.contains(m)), "{err}");
        assert!(!bad.join("report.json").exists());
    }
}

#[test]
fn validate_rejects_a_bad_scenario_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("bad.toml");
    let text = std::fs::read_to_string(scenarios().join("paper-concave-kcl.toml"))
        .unwrap()
        .replace("speed_rpm = 800.0", "speed_rpm = -800.0");
    std::fs::write(&scenario, text).unwrap();
    let o = spreadcam(&[
        "validate".as_ref(),
        scenario.as_os_str(),
        "--out".as_ref(),
        dir.path().join("r").as_os_str(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("disc.speed_rpm"), "{err}");
    assert!(!dir.path().join("r").join("report.json").exists());
}

/// The check suite's figures, pinned: a change that worsens the accuracy of
/// any check beyond its pin fails here. Pins sit a margin above what the
/// suite measured when they were set (see README), and never above the
/// paper's own figure.
#[test]
fn check_suite_figures_are_pinned() {
    let o = spreadcam(&["check".as_ref(), "--json".as_ref()]);
    let rows: Vec<serde_json::Value> = serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stdout)));
    let all_pass = rows.iter().all(|r| r["pass"].as_bool().unwrap());
    assert_eq!(
        o.status.success(),
        all_pass,
        "exit code must say whether every check passed"
    );
    for r in &rows {
        for k in ["check", "paper", "measured", "target", "unit", "pass"] {
            assert!(r.get(k).is_some(), "row lacks {k}: {r}");
        }
    }
    let figure = |prefix: &str| -> f64 {
        rows.iter()
            .find(|r| r["check"].as_str().unwrap().starts_with(prefix))
            .and_then(|r| r["measured"].as_f64())
            .unwrap_or_else(|| panic!("no figure for {prefix}"))
    };
    let pins = [
        ("rope model", 0.05),
        ("flat disc: std of per-trajectory", 1.0),
        ("flat disc: the same, ok lines", 0.7),
        ("impact screen: |mean Ω_out image − screen", 0.10),
        ("impact screen: |screen reference", 0.05),
        ("backgrounds: |mean speed − truth|, canvas", 0.3),
        ("backgrounds: |mean speed − truth|, land", 0.3),
        ("timing", 2.0),
    ];
    for (prefix, pin) in pins {
        let m = figure(prefix);
        assert!(m <= pin, "{prefix}: measured {m} exceeds its pin {pin}");
    }
}

fn sweep_file(dir: &Path, axis2: &str) -> PathBuf {
    let scenario = small_kcl(dir, "");
    let path = dir.join("sweep.toml");
    std::fs::write(
        &path,
        format!(
            "base = \"{}\"\nimages = 1\nseed = 3\n\n[[axis]]\nfield = \"disc.speed_rpm\"\nvalues = [700.0, 900.0]\n\n[[axis]]\nfield = \"disc.cone_angle_deg\"\nvalues = {axis2}\n",
            scenario.file_name().unwrap().to_string_lossy()
        ),
    )
    .unwrap();
    path
}

fn csv_without_timing(path: &Path) -> Vec<String> {
    // Drop the wall-time column: everything else is deterministic. Columns
    // are counted from the start, since the quoted error message at the end
    // may hold commas.
    let text = std::fs::read_to_string(path).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let at = header.iter().position(|c| *c == "elapsed_s").unwrap();
    text.lines()
        .map(|l| {
            let mut f: Vec<&str> = l.split(',').collect();
            f.remove(at);
            f.join(",")
        })
        .collect()
}

#[test]
fn sweep_resumes_shards_and_merges() {
    let dir = tempfile::tempdir().unwrap();
    // 50° is not a valid cone angle: that case must be recorded as failed
    // while the others run.
    let sweep = sweep_file(dir.path(), "[5.0, 50.0]");
    let full = dir.path().join("full");
    // Two of four cases fail: a partial result, exit 3 with a summary.
    let o = spreadcam(&[
        "sweep".as_ref(),
        sweep.as_os_str(),
        "--out".as_ref(),
        full.as_os_str(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("2 of 4 cases done, 2 failed: case 1 ("));
    let rows = csv_without_timing(&full.join("sweep.csv"));
    assert_eq!(rows.len(), 5, "{rows:?}");
    assert!(rows[0].starts_with("case,seed,disc.speed_rpm,disc.cone_angle_deg,"));
    let failed: Vec<&String> = rows.iter().filter(|r| r.contains(",error,")).collect();
    assert_eq!(failed.len(), 2, "{rows:?}");
    assert!(failed[0].contains("disc.cone_angle_deg"), "{}", failed[0]);
    assert!(full.join("heatmap_theta_out.svg").is_file());
    assert!(full.join("heatmap_speed.svg").is_file());

    // A second run finds every case done and leaves the records untouched.
    let case0 = full.join("cases").join("case-00000.json");
    let before = std::fs::read(&case0).unwrap();
    let mtime = std::fs::metadata(&case0).unwrap().modified().unwrap();
    let o = spreadcam(&[
        "sweep".as_ref(),
        sweep.as_os_str(),
        "--out".as_ref(),
        full.as_os_str(),
        "--allow-partial".as_ref(),
    ]);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("4 resumed"));
    assert_eq!(std::fs::read(&case0).unwrap(), before);
    assert_eq!(
        std::fs::metadata(&case0).unwrap().modified().unwrap(),
        mtime
    );

    // An interrupted sweep (a case record lost) redoes only that case, and
    // identically.
    std::fs::remove_file(full.join("cases").join("case-00002.json")).unwrap();
    let o = spreadcam(&[
        "sweep".as_ref(),
        sweep.as_os_str(),
        "--out".as_ref(),
        full.as_os_str(),
        "--allow-partial".as_ref(),
    ]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("3 resumed"));
    assert_eq!(csv_without_timing(&full.join("sweep.csv")), rows);

    // Two shards, merged, give the same table as the whole sweep.
    let mut parts = Vec::new();
    for k in ["1/2", "2/2"] {
        let part = dir.path().join(format!("part{}", &k[..1]));
        let o = spreadcam(&[
            "sweep".as_ref(),
            sweep.as_os_str(),
            "--out".as_ref(),
            part.as_os_str(),
            "--shard".as_ref(),
            k.as_ref(),
            "--allow-partial".as_ref(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(csv_without_timing(&part.join("sweep.csv")).len(), 3);
        parts.push(part);
    }
    let merged = dir.path().join("merged");
    let o = spreadcam(&[
        "merge".as_ref(),
        parts[0].as_os_str(),
        parts[1].as_os_str(),
        "--out".as_ref(),
        merged.as_os_str(),
        "--allow-partial".as_ref(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(csv_without_timing(&merged.join("sweep.csv")), rows);

    // A bad shard is refused by name.
    let o = spreadcam(&[
        "sweep".as_ref(),
        sweep.as_os_str(),
        "--out".as_ref(),
        dir.path().join("x").as_os_str(),
        "--shard".as_ref(),
        "3/2".as_ref(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--shard"));
}

/// With `[field]`, validate scores the spread pattern: the block exists,
/// its figures are in their ranges, the true-state prediction follows the
/// trays closely, and the set holds `spread_pattern.svg`; without a field
/// there is no block.
#[test]
fn validate_scores_the_spread_pattern_with_a_field() {
    let dir = tempfile::tempdir().unwrap();
    let field = "[field]\ndiscs = 2\ndisc_spacing_m = 0.8\n[trays]\ngranules = 20000\n";
    let scenario = small_kcl(dir.path(), field);
    let out = dir.path().join("report");
    let o = spreadcam(&[
        "validate".as_ref(),
        scenario.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--images".as_ref(),
        "2".as_ref(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("spread_pattern.svg").is_file());
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("## Spread pattern"), "{md}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let s = &r["spread"];
    assert_eq!(s["discs"], 2);
    assert_eq!(s["trays"]["granules_per_disc"], 20000);
    // The states that left the disc (a few may stay on it).
    let n = s["true_states"].as_u64().unwrap();
    assert!((19_000..=20_000).contains(&n), "{n}");
    let t = &s["from_true_states"];
    // The same granules flown over the size distribution: close to the trays.
    assert!(t["correlation"].as_f64().unwrap() > 0.98, "{t}");
    // 49 widths, 12 to 36 m, each with both modes.
    let cv = t["cv"].as_array().unwrap();
    assert_eq!(cv.len(), 49);
    assert_eq!(cv[0]["working_width_m"], 12.0);
    for c in cv {
        let d = c["abs_diff_pts"]["racetrack"].as_f64().unwrap();
        let want = (c["predicted_pct"]["racetrack"].as_f64().unwrap()
            - c["truth_pct"]["racetrack"].as_f64().unwrap())
        .abs();
        assert!((d - want).abs() < 1e-9);
    }
    let img = &s["from_images"];
    let c = img["correlation"].as_f64().unwrap();
    assert!(c > 0.5 && c <= 1.0, "{img}");
    assert!(img["normalised_rms"].as_f64().unwrap() >= 0.0);
    // The same lines with the exposures' true flow: scored as the others.
    let tf = &s["from_true_flow"];
    let c = tf["correlation"].as_f64().unwrap();
    assert!(c > 0.5 && c <= 1.0, "{tf}");
    assert_eq!(tf["cv"].as_array().unwrap().len(), 49);
    assert_eq!(s["reference_frames"], 0);
    // The angular flow bin by bin: 5° bins, the bins with no share of any
    // kind left out, so each kind of share still sums to one.
    let bins = s["flow_bins"].as_array().unwrap();
    assert!(bins.len() >= 10, "{}", bins.len());
    for k in ["true_share", "ring_share", "estimated_share"] {
        let sum: f64 = bins.iter().map(|b| b[k].as_f64().unwrap()).sum();
        assert!((sum - 1.0).abs() < 1e-9, "{k}: {sum}");
    }
    for b in bins {
        let lo = b["theta_vane_lo_deg"].as_f64().unwrap();
        assert_eq!(b["theta_vane_hi_deg"].as_f64().unwrap() - lo, 5.0);
    }

    // Against a reference frame: recorded, and scored as the others; more
    // frames than the bound are refused by name before anything renders.
    let run = |name: &str, frames: &str| {
        let out = dir.path().join(name);
        let o = spreadcam(&[
            "validate".as_ref(),
            scenario.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
            "--reference-frames".as_ref(),
            frames.as_ref(),
        ]);
        (o, out)
    };
    let (o, with_ref) = run("with-reference", "1");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(with_ref.join("report.json")).unwrap())
            .unwrap();
    assert_eq!(r["spread"]["reference_frames"], 1);
    let c = r["spread"]["from_images"]["correlation"].as_f64().unwrap();
    assert!(c > 0.5 && c <= 1.0, "{c}");
    let (o, too_many) = run("too-many", "65");
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("reference_frames") && err.contains("64"),
        "{err}"
    );
    assert!(!too_many.join("report.json").exists());

    // No field, no block.
    let plain = small_kcl(dir.path(), "");
    let out2 = dir.path().join("plain");
    let o = spreadcam(&[
        "validate".as_ref(),
        plain.as_os_str(),
        "--out".as_ref(),
        out2.as_os_str(),
    ]);
    assert!(o.status.success());
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out2.join("report.json")).unwrap()).unwrap();
    assert!(r.get("spread").is_none());
    assert!(!out2.join("spread_pattern.svg").exists());
}
