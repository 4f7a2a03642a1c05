//! The same inputs give the same bytes whatever the number of threads,
//! apart from exactly the timing fields README names:
//! `summary.json` `timings_ms`; `report.json` `mean_pipeline_ms` and each
//! `per_image` entry's `pipeline_ms` and `render_ms`; the sentence
//! "Pipeline time … ms per image" of `report.md`; and `outputs.json`'s
//! `run_id` (a digest of the bytes, timings included). (`sweep.csv`'s
//! `elapsed_s`, the case records' `elapsed_s` and `check`'s timing row are
//! the others, in commands this test does not run.)

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

/// The paper's KCl scenario on a 336 × 340 sensor of the same field.
fn small_kcl(dir: &Path) -> std::path::PathBuf {
    // 9 µm · 1008 / 336 = 27 µm: the field of view of the full sensor.
    crate::small_scenario(
        dir,
        "paper-concave-kcl.toml",
        336,
        &[("height_px", toml::Value::Integer(340))],
    )
}

fn run(threads: usize, args: &[&std::ffi::OsStr]) {
    let o = Command::new(env!("CARGO_BIN_EXE_spreadcam"))
        .args(args)
        .env("RAYON_NUM_THREADS", threads.to_string())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Removes the named timing fields of one JSON file.
fn drop_timings(file: &str, v: &mut serde_json::Value) {
    let obj = |v: &mut serde_json::Value| v.as_object_mut().unwrap().clone();
    match file {
        "summary.json" => {
            let mut o = obj(v);
            assert!(
                o.remove("timings_ms").is_some(),
                "summary.json has timings_ms"
            );
            *v = o.into();
        }
        "report.json" => {
            let mut o = obj(v);
            assert!(o.remove("mean_pipeline_ms").is_some());
            for img in o["per_image"].as_array_mut().unwrap() {
                let i = img.as_object_mut().unwrap();
                assert!(i.remove("pipeline_ms").is_some());
                assert!(i.remove("render_ms").is_some());
            }
            *v = o.into();
        }
        "outputs.json" => {
            let mut o = obj(v);
            assert!(o.remove("run_id").is_some());
            *v = o.into();
        }
        _ => {}
    }
}

/// Every output file's bytes, the named timing fields removed.
fn normalised(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    for set in std::fs::read_dir(dir).unwrap() {
        let set = set.unwrap().path();
        for f in std::fs::read_dir(&set).unwrap() {
            let p = f.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            let mut bytes = std::fs::read(&p).unwrap();
            if matches!(
                name.as_str(),
                "summary.json" | "report.json" | "outputs.json"
            ) {
                let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
                drop_timings(&name, &mut v);
                bytes = serde_json::to_vec(&v).unwrap();
            } else if name == "report.md" {
                let text = String::from_utf8(bytes).unwrap();
                let (head, rest) = text.split_once(" Pipeline time ").unwrap();
                let (_, tail) = rest.split_once(" ms per image (mean).").unwrap();
                bytes = format!("{head}{tail}").into_bytes();
            }
            let rel = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
            out.insert(rel, bytes);
        }
    }
    out
}

#[test]
fn outputs_are_the_same_bytes_on_1_2_and_4_threads_apart_from_timings() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = small_kcl(tmp.path());
    let mut results = Vec::new();
    for threads in [1, 2, 4] {
        let dir = tmp.path().join(format!("t{threads}"));
        let r = dir.join("render");
        run(
            threads,
            &[
                "render".as_ref(),
                scenario.as_os_str(),
                "--out".as_ref(),
                r.as_os_str(),
            ],
        );
        run(
            threads,
            &[
                "measure".as_ref(),
                r.join("exposure-000.png").as_os_str(),
                "--rig".as_ref(),
                r.join("rig.toml").as_os_str(),
                "--out".as_ref(),
                dir.join("measure").as_os_str(),
            ],
        );
        run(
            threads,
            &[
                "validate".as_ref(),
                scenario.as_os_str(),
                "--images".as_ref(),
                "2".as_ref(),
                "--out".as_ref(),
                dir.join("validate").as_os_str(),
            ],
        );
        results.push(normalised(&dir));
    }
    let files: Vec<&String> = results[0].keys().collect();
    assert!(files.len() >= 15, "{files:?}");
    for (threads, r) in [(2, &results[1]), (4, &results[2])] {
        assert_eq!(r.keys().collect::<Vec<_>>(), files);
        for f in &files {
            assert!(
                r[*f] == results[0][*f],
                "{f} differs between 1 and {threads} threads"
            );
        }
    }
}
