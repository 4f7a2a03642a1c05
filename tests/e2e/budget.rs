//! End-to-end tests of `spreadcam budget` and of `validate --rig`.

use std::path::Path;
use std::process::{Command, Output};

fn spreadcam(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spreadcam"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn row<'a>(r: &'a serde_json::Value, key: &str) -> &'a serde_json::Value {
    r["quantities"]
        .as_array()
        .unwrap()
        .iter()
        .find(|q| q["quantity"] == key)
        .unwrap()
}

#[test]
fn budget_sensitivities_follow_the_closed_forms_and_a_direct_validate() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().to_path_buf();
    let scenario = crate::small_scenario(&dir, "paper-concave-kcl.toml", 336, &[]);
    let unc = dir.join("unc.toml");
    std::fs::write(
        &unc,
        "[budget]\nspeed_pct = 0.5\nk1 = 0.005\n[monte_carlo]\nsamples = 4\n",
    )
    .unwrap();
    let out = dir.join("out");
    let o = spreadcam(&[
        "budget".as_ref(),
        scenario.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--uncertainties".as_ref(),
        unc.as_os_str(),
        "--images".as_ref(),
        "1".as_ref(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = json(&out.join("budget.json"));
    // Every velocity the pipeline reports is ω times a function of the
    // angles (docs/model.md §4), so a disc speed off by δ % moves the speed
    // error by (1 + e₀/100) %/% and leaves θ_out alone, but for the
    // ballistic correction (§18): ω sets the modelled speed and so the
    // predicted bend, a coupling of order bend × δ (≈ 0.05° × 1 % on θ_out,
    // 1e-3 on the slope), far below the closed form's own effect.
    let e0 = r["baseline"]["speed_err_mean_pct"].as_f64().unwrap();
    let speed = row(&r, "speed_pct");
    let s = speed["speed_pct_per_unit"].as_f64().unwrap();
    assert!((s - (1.0 + e0 / 100.0)).abs() < 5e-3, "{s} vs {e0}");
    assert!(speed["theta_out_deg_per_unit"].as_f64().unwrap().abs() < 5e-3);
    // Its tolerance is the speed target over that slope.
    let tol = speed["tolerance"].as_f64().unwrap();
    assert!((tol - 0.2 / s).abs() < 1e-9, "{tol}");
    let csv = std::fs::read_to_string(out.join("budget.csv")).unwrap();
    assert_eq!(csv.lines().count(), 13, "a header and a row per quantity");
    assert!(
        std::fs::read_to_string(out.join("budget.svg"))
            .unwrap()
            .contains("<svg")
    );
    assert_eq!(r["combined"]["mc_samples"], 4);
    // The k1 slope is the difference of two direct validations at the
    // rigs the budget wrote.
    let mean = |rig: &str| {
        let vout = dir.join(format!("v-{rig}"));
        let o = spreadcam(&[
            "validate".as_ref(),
            scenario.as_os_str(),
            "--out".as_ref(),
            vout.as_os_str(),
            "--rig".as_ref(),
            out.join("rigs").join(format!("{rig}.toml")).as_os_str(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        json(&vout.join("report.json"))["errors"]["theta_out_deg"]["mean"]
            .as_f64()
            .unwrap()
    };
    let direct = (mean("k1+") - mean("k1-")) / (2.0 * 0.02);
    let k1 = row(&r, "k1")["theta_out_deg_per_unit"].as_f64().unwrap();
    assert!((direct - k1).abs() <= 0.1 * k1.abs(), "{direct} vs {k1}");
    // A second run resumes every case from the journal.
    let o = spreadcam(&[
        "budget".as_ref(),
        scenario.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--uncertainties".as_ref(),
        unc.as_os_str(),
        "--images".as_ref(),
        "1".as_ref(),
    ]);
    assert!(o.status.success());
    assert_eq!(json(&out.join("budget.json")), r);
}

#[test]
fn a_bad_budget_file_names_the_key() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().to_path_buf();
    let scenario = crate::small_scenario(&dir, "paper-concave-kcl.toml", 336, &[]);
    let unc = dir.join("unc.toml");
    std::fs::write(&unc, "[budget]\ntilt_z_deg = 0.1\n").unwrap();
    let o = spreadcam(&[
        "budget".as_ref(),
        scenario.as_os_str(),
        "--out".as_ref(),
        dir.join("out").as_os_str(),
        "--uncertainties".as_ref(),
        unc.as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("budget.tilt_z_deg"), "{err}");
    assert!(!dir.join("out").exists(), "nothing written");
}
