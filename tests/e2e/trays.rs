//! End-to-end tests of `spreadcam trays` (the simulated tray test) and of
//! the landings a `[field]` adds to `simulate`'s truth.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn shipped() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper-concave-kcl.toml");
    std::fs::read_to_string(path).unwrap()
}

/// The paper's KCl scenario with `extra` appended, written into `dir`.
fn scenario(dir: &Path, extra: &str) -> PathBuf {
    let path = dir.join("scenario.toml");
    std::fs::write(&path, format!("{}\n{extra}\n", shipped())).unwrap();
    path
}

fn spreadcam(args: &[&std::ffi::OsStr], threads: usize) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spreadcam"))
        .args(args)
        .env("RAYON_NUM_THREADS", threads.to_string())
        .output()
        .unwrap()
}

fn trays(scenario: &Path, out: &Path, extra: &[&str], threads: usize) -> Output {
    let mut args: Vec<&std::ffi::OsStr> = vec![
        "trays".as_ref(),
        scenario.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ];
    args.extend(extra.iter().map(|a| std::ffi::OsStr::new(*a)));
    spreadcam(&args, threads)
}

const TWIN: &str = "[field]\ndiscs = 2\ndisc_spacing_m = 1.0\nforward_speed_m_s = 4.0\n\
                    [trays]\nsize_m = 0.5\nspan_m = 30.0\ngranules = 4000\n";

#[test]
fn trays_writes_the_pattern_and_its_report() {
    let dir = tempfile::tempdir().unwrap();
    let s = scenario(dir.path(), TWIN);
    let out = dir.path().join("out");
    let o = trays(&s, &out, &[], 2);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("trays.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("tray,y_center_m,mass_g,rate_kg_per_ha"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    // ±30 m in 0.5 m trays; tray k centred at −29.75 + 0.5 k.
    assert_eq!(rows.len(), 120);
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[0], k as f64);
        assert!((r[1] - (-29.75 + 0.5 * k as f64)).abs() < 1e-9);
        // mass_g = rate (kg/ha) × 1e-4 × 0.25 m² × 1000 g/kg.
        assert!((r[2] - r[3] * 0.025).abs() < 1e-4 + 1e-4 * r[2], "{r:?}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("trays.json")).unwrap()).unwrap();
    assert_eq!(json["granules_per_disc"], 4000);
    assert_eq!(json["seed"], 2026);
    assert_eq!(json["field_defaulted"], false);
    assert_eq!(json["discs"].as_array().unwrap().len(), 2);
    let recovery = json["recovery_pct"].as_f64().unwrap();
    assert!(recovery > 99.0 && recovery <= 100.0, "{recovery}");
    // What the row holds per metre of travel: ṁ per disc × 2 / v × recovery,
    // i.e. Σ mass_g / tray size.
    let held_kg_per_m = rows.iter().map(|r| r[2]).sum::<f64>() * 1e-3 / 0.5;
    let want = 2.0 * 0.15 / 4.0 * recovery / 100.0;
    assert!(
        (held_kg_per_m - want).abs() < 1e-6,
        "{held_kg_per_m} vs {want}"
    );
    let cv = json["cv"].as_array().unwrap();
    assert_eq!(cv.len(), 49);
    assert_eq!(cv[0]["working_width_m"], 12.0);
    assert_eq!(cv[48]["working_width_m"], 36.0);
    // The working width is the last admissible width, and its CV ≤ 15 %.
    if let Some(w) = json["working_width_m"]["racetrack"].as_f64() {
        let ivs = json["admissible_intervals_m"]["racetrack"]
            .as_array()
            .unwrap();
        assert_eq!(ivs.last().unwrap()[1].as_f64(), Some(w));
        let at = cv.iter().find(|c| c["working_width_m"] == w).unwrap();
        assert!(at["cv_racetrack_pct"].as_f64().unwrap() <= 15.0);
    }
    // The twin's fan mirrors the measured disc's (still air).
    let fan = |i: usize, k: &str| json["discs"][i]["fan"][k].as_f64().unwrap();
    assert!((fan(0, "centroid_m") + fan(1, "centroid_m")).abs() < 1e-9);
    assert!((fan(0, "width_m") - fan(1, "width_m")).abs() < 1e-9);
    let listing = std::fs::read_to_string(out.join("outputs.json")).unwrap();
    assert!(listing.contains("trays.csv") && listing.contains("\"trays\""));
}

#[test]
fn trays_is_deterministic_whatever_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let s = scenario(dir.path(), TWIN);
    let read = |threads: usize| {
        let out = dir.path().join(format!("out-{threads}"));
        let o = trays(&s, &out, &["--granules", "70000", "--seed", "11"], threads);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        ["trays.csv", "trays.json", "outputs.json"].map(|f| std::fs::read(out.join(f)).unwrap())
    };
    // 70000 granules: more than two parallel chunks.
    let one = read(1);
    assert_eq!(one, read(2));
    // Another seed, another throw.
    let out = dir.path().join("other");
    assert!(
        trays(&s, &out, &["--granules", "70000"], 2)
            .status
            .success()
    );
    assert_ne!(
        std::fs::read(out.join("trays.csv")).unwrap(),
        one[0],
        "the seed changes the granules"
    );
}

#[test]
fn trays_without_a_field_says_it_uses_the_default() {
    let dir = tempfile::tempdir().unwrap();
    let s = scenario(dir.path(), "");
    let out = dir.path().join("out");
    let o = trays(&s, &out, &["--mass-kg", "0.05"], 2);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no [field]"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("trays.json")).unwrap()).unwrap();
    assert_eq!(json["field_defaulted"], true);
    assert_eq!(json["field"]["disc_height_m"], 0.8);
    // 0.05 kg of KCl granules of 3.15e-5 kg on average.
    let n = json["granules_per_disc"].as_u64().unwrap();
    assert!((1580..1600).contains(&n), "{n}");
}

#[test]
fn trays_refuses_bad_input_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let s = scenario(dir.path(), "");
    let out = dir.path().join("out");
    let o = trays(&s, &out, &["--granules", "0"], 2);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--granules = 0"));
    let o = trays(&s, &out, &["--granules", "5", "--mass-kg", "1"], 2);
    assert_eq!(o.status.code(), Some(2), "clap refuses both");
    let bad = scenario(dir.path(), "[trays]\nspan_m = 30.3\n");
    let o = trays(&bad, &out, &[], 2);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("trays.span_m"));
    assert!(!out.exists(), "nothing written on an error");
}

#[test]
fn simulate_with_a_field_adds_landings_only() {
    let dir = tempfile::tempdir().unwrap();
    let run = |extra: &str, name: &str| {
        let s = scenario(dir.path(), extra);
        let out = dir.path().join(name);
        let args = [
            "simulate".as_ref(),
            s.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ];
        let o = spreadcam(&args, 2);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let text = std::fs::read_to_string(out.join("truth.json")).unwrap();
        serde_json::from_str::<serde_json::Value>(&text).unwrap()
    };
    let plain = run("", "plain");
    let with = run("[field]\n", "with");
    let (a, b) = (
        plain["granules"].as_array().unwrap(),
        with["granules"].as_array().unwrap(),
    );
    assert_eq!(a.len(), b.len());
    for (ga, gb) in a.iter().zip(b) {
        assert!(ga.get("landing_m").is_none() && ga.get("t_land_s").is_none());
        let mut stripped = gb.as_object().unwrap().clone();
        let landing = stripped.remove("landing_m").unwrap();
        let t_land = stripped.remove("t_land_s").unwrap().as_f64().unwrap();
        assert_eq!(&serde_json::Value::Object(stripped), ga);
        // Behind the tractor (default heading), after the outlet.
        assert!(landing[0].as_f64().unwrap() < -3.0, "{landing}");
        assert!(t_land > gb["t_out_s"].as_f64().unwrap() + 0.2);
    }
}
