//! End-to-end tests of whole output sets: every command's `--out` holds
//! either the old set or the new one, never a mixture, and a directory of
//! the user's own files is never replaced.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn spreadcam() -> Command {
    Command::new(env!("CARGO_BIN_EXE_spreadcam"))
}

fn run(args: &[&std::ffi::OsStr]) -> Output {
    spreadcam().args(args).output().expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The paper's KCl scenario on a 160 × 160 sensor of the same field of view.
fn small_scenario(dir: &Path) -> PathBuf {
    crate::small_scenario(dir, "paper-concave-kcl.toml", 160, &[])
}

fn render(scenario: &Path, out: &Path, images: usize) -> Output {
    run(&[
        "render".as_ref(),
        scenario.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--images".as_ref(),
        images.to_string().as_ref(),
    ])
}

/// Every file under `dir` (relative path → bytes).
fn contents(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// The file names `outputs.json` lists.
fn listed(dir: &Path) -> Vec<String> {
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("outputs.json")).unwrap()).unwrap();
    v["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap().to_string())
        .collect()
}

#[test]
fn rerendering_with_fewer_images_leaves_no_stale_exposure() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = small_scenario(tmp.path());
    let out = tmp.path().join("render");
    assert!(render(&scenario, &out, 2).status.success());
    assert!(out.join("exposure-001.png").is_file());
    let o = render(&scenario, &out, 1);
    assert!(o.status.success(), "{}", stderr(&o));
    let want = ["exposure-000.png", "outputs.json", "rig.toml", "truth.json"];
    assert_eq!(names(&out), want);
    assert_eq!(listed(&out), ["exposure-000.png", "rig.toml", "truth.json"]);
    // Nothing is left beside the set either.
    assert_eq!(
        names(tmp.path()),
        ["render", "small-paper-concave-kcl.toml"]
    );
}

#[test]
fn a_measure_that_fails_midway_leaves_the_previous_set() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = small_scenario(tmp.path());
    let r = tmp.path().join("render");
    assert!(render(&scenario, &r, 1).status.success());
    let out = tmp.path().join("measure");
    let measure = |fail_after: Option<&str>| {
        let mut c = spreadcam();
        c.arg("measure")
            .arg(r.join("exposure-000.png"))
            .arg("--rig")
            .arg(r.join("rig.toml"))
            .arg("--out")
            .arg(&out)
            .arg("--no-refine");
        if let Some(n) = fail_after {
            c.env("SPREADCAM_FAIL_AFTER_FILES", n);
        }
        c.output().unwrap()
    };
    let o = measure(None);
    assert!(o.status.success(), "{}", stderr(&o));
    let before = contents(&out);
    assert_eq!(before.len(), 7, "{:?}", before.keys());
    // The second run crashes after two of its six files.
    let o = measure(Some("2"));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("SPREADCAM_FAIL_AFTER_FILES"),
        "{}",
        stderr(&o)
    );
    assert_eq!(contents(&out), before);
    assert_eq!(
        names(tmp.path()),
        ["measure", "render", "small-paper-concave-kcl.toml"]
    );
}

/// A tiny deterministic generator for the kill times.
fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn copy_dir(from: &Path, to: &Path) {
    let _ = std::fs::remove_dir_all(to);
    for (rel, bytes) in contents(from) {
        let p = to.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, bytes).unwrap();
    }
}

#[test]
fn a_render_killed_at_any_moment_leaves_the_old_set_or_the_new_one() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = small_scenario(tmp.path());
    // The two sets a killed run may leave: the old one (2 images) and the
    // new one (6 images; rendering is deterministic).
    let old_ref = tmp.path().join("old");
    assert!(render(&scenario, &old_ref, 2).status.success());
    let new_ref = tmp.path().join("new");
    let t = std::time::Instant::now();
    assert!(render(&scenario, &new_ref, 6).status.success());
    let full_ms = t.elapsed().as_millis() as u64 + 1;
    let (old, new) = (contents(&old_ref), contents(&new_ref));
    assert_ne!(
        old.keys().collect::<Vec<_>>(),
        new.keys().collect::<Vec<_>>()
    );
    let out = tmp.path().join("out");
    let mut seen = [0usize; 2];
    let mut rng = 42u64;
    for _ in 0..10 {
        copy_dir(&old_ref, &out);
        let mut child = spreadcam()
            .arg("render")
            .arg(&scenario)
            .arg("--out")
            .arg(&out)
            .args(["--images", "6"])
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        // Anywhere from the start to a little past a whole run.
        let ms = splitmix(&mut rng) % (full_ms + full_ms / 5);
        std::thread::sleep(std::time::Duration::from_millis(ms));
        let _ = child.kill(); // SIGKILL
        child.wait().unwrap();
        let now = contents(&out);
        if now == old {
            seen[0] += 1;
        } else if now == new {
            seen[1] += 1;
        } else {
            panic!(
                "killed after {ms} ms: a mixed set {:?}",
                now.keys().collect::<Vec<_>>()
            );
        }
    }
    eprintln!("old set kept {} times, new set {} times", seen[0], seen[1]);
}

#[test]
fn a_foreign_out_directory_is_refused_and_kept() {
    let tmp = tempfile::tempdir().unwrap();
    let mine = tmp.path().join("thesis");
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(mine.join("chapter1.tex"), "precious").unwrap();
    let scenario = small_scenario(tmp.path());
    for args in [
        vec!["render".as_ref(), scenario.as_os_str()],
        vec!["simulate".as_ref(), scenario.as_os_str()],
        vec!["validate".as_ref(), scenario.as_os_str()],
        vec!["check".as_ref()],
    ] {
        let mut a = args.clone();
        a.extend(["--out".as_ref(), mine.as_os_str()]);
        let o = run(&a);
        assert_eq!(o.status.code(), Some(1), "{:?}: {}", args, stderr(&o));
        assert!(stderr(&o).contains("did not write"), "{}", stderr(&o));
        assert_eq!(names(&mine), ["chapter1.tex"]);
        assert_eq!(
            std::fs::read(mine.join("chapter1.tex")).unwrap(),
            b"precious"
        );
    }
}

#[test]
fn measure_refuses_a_rig_that_is_not_part_of_the_render_set() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = small_scenario(tmp.path());
    let r = tmp.path().join("render");
    assert!(render(&scenario, &r, 1).status.success());
    let measure = |image: &Path, rig: &Path| {
        run(&[
            "measure".as_ref(),
            image.as_os_str(),
            "--rig".as_ref(),
            rig.as_os_str(),
            "--out".as_ref(),
            tmp.path().join("m").as_os_str(),
        ])
    };
    // A rig dropped into the set afterwards.
    let stray = r.join("edited-rig.toml");
    std::fs::copy(r.join("rig.toml"), &stray).unwrap();
    let o = measure(&r.join("exposure-000.png"), &stray);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(
        err.contains("edited-rig.toml is not part of the render set in"),
        "{err}"
    );
    assert!(err.contains("outputs.json, run id "), "{err}");
    // And an image beside the rig that the set does not list.
    let stray_image = r.join("exposure-009.png");
    std::fs::copy(r.join("exposure-000.png"), &stray_image).unwrap();
    let o = measure(&stray_image, &r.join("rig.toml"));
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("exposure-009.png is not part of the render set"));
    // An --out that is the render set itself would replace it: refused.
    let o = run(&[
        "measure".as_ref(),
        r.join("exposure-000.png").as_os_str(),
        "--rig".as_ref(),
        r.join("rig.toml").as_os_str(),
        "--out".as_ref(),
        r.as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("is the directory of the rig"),
        "{}",
        stderr(&o)
    );
    assert!(r.join("truth.json").is_file());
    // The set's own files are measured.
    let o = measure(&r.join("exposure-000.png"), &r.join("rig.toml"));
    assert!(o.status.success(), "{}", stderr(&o));
}
