//! End-to-end tests of the exit codes (0 only for a whole job, 1 for an
//! error, 3 for a partial result), of `--allow-partial`, of `check --out`
//! failing before the suite, and of `--shard auto` under Slurm.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const SLURM: [&str; 4] = [
    "SLURM_ARRAY_TASK_ID",
    "SLURM_ARRAY_TASK_COUNT",
    "SLURM_ARRAY_TASK_MIN",
    "SLURM_ARRAY_TASK_STEP",
];

/// The binary with no Slurm variables of its own environment, and `env` set.
fn spreadcam(args: &[&std::ffi::OsStr], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_spreadcam"));
    for v in SLURM {
        c.env_remove(v);
    }
    c.args(args).envs(env.iter().copied()).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A sweep over `disc.speed_rpm` of the paper's KCl scenario on a 160 × 160
/// sensor, one exposure per case.
fn sweep_file(dir: &Path, field: &str, values: &str) -> PathBuf {
    let base = crate::small_scenario(dir, "paper-concave-kcl.toml", 160, &[]);
    let base = base.file_name().unwrap().to_string_lossy().into_owned();
    let path = dir.join("sweep.toml");
    std::fs::write(
        &path,
        format!(
            "base = \"{base}\"\nimages = 1\nseed = 5\n\n[[axis]]\nfield = \"{field}\"\nvalues = {values}\n"
        ),
    )
    .unwrap();
    path
}

fn sweep(file: &Path, out: &Path, extra: &[&str], env: &[(&str, &str)]) -> Output {
    let mut args: Vec<&std::ffi::OsStr> = vec![
        "sweep".as_ref(),
        file.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ];
    args.extend(extra.iter().map(std::ffi::OsStr::new));
    spreadcam(&args, env)
}

/// The case numbers of `sweep.csv`.
fn csv_cases(dir: &Path) -> Vec<usize> {
    std::fs::read_to_string(dir.join("sweep.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect()
}

#[test]
fn a_sweep_with_failed_cases_exits_3_with_a_one_line_summary() {
    let tmp = tempfile::tempdir().unwrap();
    let file = sweep_file(tmp.path(), "disc.speed_rpm", "[-5.0, 800.0, 25000.0]");
    let out = tmp.path().join("out");
    let o = sweep(&file, &out, &[], &[]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let err = stderr(&o);
    let line = err.lines().last().unwrap();
    assert!(
        line.starts_with(
            "1 of 3 cases done, 2 failed: case 0 (disc.speed_rpm = -5 is out of range: allowed (0, 20000]), case 2 (disc.speed_rpm = 25000"
        ),
        "{err}"
    );
    // The partial result is written all the same.
    assert_eq!(csv_cases(&out), [0, 1, 2]);
    // --allow-partial: exit 0, the summary still printed.
    let o = sweep(&file, &out, &["--allow-partial"], &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("1 of 3 cases done, 2 failed: case 0 ("));
}

#[test]
fn a_sweep_in_which_every_case_fails_exits_3() {
    let tmp = tempfile::tempdir().unwrap();
    let file = sweep_file(tmp.path(), "disc.speed_rpm", "[-1.0, -2.0]");
    let o = sweep(&file, &tmp.path().join("out"), &[], &[]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("0 of 2 cases done, 2 failed: case 0 (disc.speed_rpm = -1"));
}

#[test]
fn an_axis_typo_fails_before_any_case_naming_the_field() {
    let tmp = tempfile::tempdir().unwrap();
    let file = sweep_file(tmp.path(), "disc.speed_rmp", "[700.0, 800.0]");
    let out = tmp.path().join("out");
    let o = sweep(&file, &out, &[], &[]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("axis disc.speed_rmp"), "{err}");
    assert!(err.contains("unknown field `speed_rmp`"), "{err}");
    assert!(
        !out.exists(),
        "nothing is written for a sweep that cannot run"
    );
}

#[test]
fn merging_one_of_three_shards_exits_3_and_all_three_exit_0() {
    let tmp = tempfile::tempdir().unwrap();
    let file = sweep_file(tmp.path(), "disc.speed_rpm", "[700.0, 800.0, 900.0]");
    let parts: Vec<PathBuf> = (1..=3)
        .map(|k| {
            let part = tmp.path().join(format!("part{k}"));
            let o = sweep(&file, &part, &["--shard", &format!("{k}/3")], &[]);
            assert!(o.status.success(), "{}", stderr(&o));
            assert_eq!(csv_cases(&part), [k - 1]);
            part
        })
        .collect();
    let merge = |parts: &[&PathBuf], out: &str, extra: &[&str]| {
        let mut args: Vec<&std::ffi::OsStr> = vec!["merge".as_ref()];
        args.extend(parts.iter().map(|p| p.as_os_str()));
        let out = tmp.path().join(out);
        args.extend(["--out".as_ref(), out.as_os_str()]);
        args.extend(extra.iter().map(std::ffi::OsStr::new));
        spreadcam(&args, &[])
    };
    let o = merge(&[&parts[0]], "one", &[]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("1 of 3 cases done, 2 missing"),
        "{}",
        stderr(&o)
    );
    assert_eq!(csv_cases(&tmp.path().join("one")), [0]);
    let o = merge(&[&parts[0]], "one", &["--allow-partial"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("1 of 3 cases done, 2 missing"));
    let o = merge(&[&parts[0], &parts[1], &parts[2]], "all", &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(csv_cases(&tmp.path().join("all")), [0, 1, 2]);
    // A part whose sweep never finished (no outputs.json) is reported.
    std::fs::remove_file(parts[2].join("outputs.json")).unwrap();
    let o = merge(&[&parts[0], &parts[1], &parts[2]], "again", &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("part3: no outputs.json"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn check_out_on_an_unwritable_path_fails_before_the_suite() {
    let tmp = tempfile::tempdir().unwrap();
    // A path under a regular file: not writable even by root.
    let file = tmp.path().join("file.txt");
    std::fs::write(&file, "x").unwrap();
    let out = file.join("out");
    let o = spreadcam(&["check".as_ref(), "--out".as_ref(), out.as_os_str()], &[]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("--out"), "{err}");
    // The suite never ran: it prints its table on stdout.
    assert!(
        o.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
}

#[test]
fn shard_auto_takes_the_shard_from_slurm_array_variables() {
    let tmp = tempfile::tempdir().unwrap();
    // Cases that fail at once (out of range): the shard's choice is what
    // is tested, so --allow-partial.
    let file = sweep_file(
        tmp.path(),
        "disc.speed_rpm",
        "[-1.0, -2.0, -3.0, -4.0, -5.0]",
    );
    let out = tmp.path().join("task");
    // sbatch --array=1-2: task 2 is shard 2 of 2, cases 1 and 3.
    let env = [
        ("SLURM_ARRAY_TASK_ID", "2"),
        ("SLURM_ARRAY_TASK_COUNT", "2"),
        ("SLURM_ARRAY_TASK_MIN", "1"),
    ];
    let o = sweep(&file, &out, &["--shard", "auto", "--allow-partial"], &env);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("shard 2/2"), "{}", stderr(&o));
    assert_eq!(csv_cases(&out), [1, 3]);
    // sbatch --array=0-2: task 0 is shard 1 of 3, cases 0 and 3.
    let out = tmp.path().join("task0");
    let env = [
        ("SLURM_ARRAY_TASK_ID", "0"),
        ("SLURM_ARRAY_TASK_COUNT", "3"),
        ("SLURM_ARRAY_TASK_MIN", "0"),
    ];
    let o = sweep(&file, &out, &["--shard", "auto", "--allow-partial"], &env);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(csv_cases(&out), [0, 3]);
    // Outside a job array, and with an id past the array.
    let o = sweep(&file, &tmp.path().join("x"), &["--shard", "auto"], &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("SLURM_ARRAY_TASK_ID is not set"),
        "{}",
        stderr(&o)
    );
    let env = [
        ("SLURM_ARRAY_TASK_ID", "4"),
        ("SLURM_ARRAY_TASK_COUNT", "3"),
        ("SLURM_ARRAY_TASK_MIN", "1"),
    ];
    let o = sweep(&file, &tmp.path().join("y"), &["--shard", "auto"], &env);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("SLURM_ARRAY_TASK_ID = 4"),
        "{}",
        stderr(&o)
    );
    assert!(!tmp.path().join("y").exists());
}
