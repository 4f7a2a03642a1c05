//! Fuzzing of every input a user hands spreadcam: scenario files (with
//! `[field]`, `[trays]`, a tilted camera and `[markers]`, thrown to the
//! trays), rig files, image files, images measured with rigs, SPREAD files
//! (resolved and flown to a pattern and its CV curve), pose marks, and the
//! binary on the files it parses by hand (OpenCV calibrations, points CSV).
//!
//! Inputs are made by structure-aware mutation of the shipped files (numeric
//! fields replaced by NaN, ±inf, −0, huge, tiny or negative values; keys
//! deleted, duplicated, retyped or invented) and by random small images with
//! random rigs. Each input must give either a result whose numbers are
//! finite or an error that names what is wrong; never a panic, an abort, an
//! allocation beyond the memory cap or a run beyond the time limit.
//!
//! The parent process runs each target in a child process of this same
//! binary under an address-space cap (`ulimit -v`), so an allocation the
//! cap refuses aborts the child and fails the run instead of the machine.
//! A child that dies is run again with tracing to name the input that
//! killed it.
//!
//! `FUZZ_CASES` sets the number of inputs per target (default 750, about
//! half a minute in all on two cores); `FUZZ_SEED` the seed (default 1);
//! `FUZZ_TARGETS` a comma-separated subset of
//! `scenario,rig,image,measure,spread,pose,files`.
//! The closing line is `fuzz: N passed, M failed` over the targets.

mod inputs;
mod targets;

use std::process::{Command, ExitCode};
use std::time::Instant;

/// Address-space cap of a child, KiB: the bound on what any accepted input
/// may use (2 GB), counting what the test binary itself maps.
const MEMORY_CAP_KIB: u64 = 2_000_000;

fn env_u64(name: &str, default: u64) -> u64 {
    match std::env::var(name) {
        Ok(v) => v.trim().parse().unwrap_or_else(|_| {
            eprintln!("{name} = {v:?} is not a whole number; using {default}");
            default
        }),
        Err(_) => default,
    }
}

fn main() -> ExitCode {
    // `cargo test` passes libtest flags (`--quiet`, filters): a child is
    // recognised by its environment alone.
    if let Ok(target) = std::env::var("FUZZ_WORKER_TARGET") {
        return worker(&target);
    }
    // The harness's own known answer: the CRC every PNG ends with (IEND's
    // type, no data), or the header mutations would be rejected for their
    // checksum instead of their dimensions.
    if inputs::crc32(b"IEND") != 0xAE42_6082 {
        println!("fuzz: 0 passed, 1 failed (crc32 self-check)");
        return ExitCode::FAILURE;
    }
    let cases = env_u64("FUZZ_CASES", 750);
    let seed = env_u64("FUZZ_SEED", 1);
    let wanted = std::env::var("FUZZ_TARGETS").unwrap_or_else(|_| targets::NAMES.join(","));
    let mut passed = 0;
    let mut failed = 0;
    for target in wanted.split(',').map(str::trim).filter(|t| !t.is_empty()) {
        if !targets::NAMES.contains(&target) {
            eprintln!(
                "fuzz: unknown target {target:?}; known: {:?}",
                targets::NAMES
            );
            failed += 1;
            continue;
        }
        let t0 = Instant::now();
        match run_child(target, seed, 0, cases, false) {
            Ok(stats) => {
                passed += 1;
                println!(
                    "fuzz {target}: {cases} inputs ({stats}), seed {seed}, ok in {:.1} s",
                    t0.elapsed().as_secs_f64()
                );
            }
            Err(why) => {
                failed += 1;
                println!("fuzz {target}: FAILED: {why}");
            }
        }
    }
    println!("fuzz: {passed} passed, {failed} failed");
    if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

/// Runs inputs `start..end` of `target` in a capped child; on a crash, runs
/// them again with tracing to name the input.
/// Returns the worker's counts, "A accepted, R refused".
fn run_child(target: &str, seed: u64, start: u64, end: u64, trace: bool) -> Result<String, String> {
    let exe = std::env::current_exe().map_err(|e| format!("current_exe: {e}"))?;
    let out = Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {MEMORY_CAP_KIB} && exec \"$0\""))
        .arg(&exe)
        .env("FUZZ_WORKER_TARGET", target)
        .env("FUZZ_SEED", seed.to_string())
        .env("FUZZ_START", start.to_string())
        .env("FUZZ_END", end.to_string())
        .env("FUZZ_TRACE", if trace { "1" } else { "0" })
        .output()
        .map_err(|e| format!("spawning the worker: {e}"))?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    if out.status.success() {
        let counts = stderr
            .lines()
            .filter_map(|l| l.strip_prefix("fuzz-stats "))
            .next_back()
            .and_then(|l| l.split_once(' '))
            .map(|(a, r)| format!("{a} accepted, {r} refused"))
            .unwrap_or_else(|| "no counts".into());
        return Ok(counts);
    }
    if !trace {
        // Name the input: the traced run prints each index before it runs.
        run_child(target, seed, start, end, true)?;
    }
    let last = stderr
        .lines()
        .filter_map(|l| l.strip_prefix("fuzz-input "))
        .next_back()
        .unwrap_or("?");
    let tail: Vec<&str> = stderr.lines().rev().take(12).collect();
    Err(format!(
        "worker exited with {} at input {last} (FUZZ_SEED={seed}); last lines:\n{}",
        out.status,
        tail.into_iter().rev().collect::<Vec<_>>().join("\n")
    ))
}

/// The child: runs its inputs and exits non-zero on the first failure.
fn worker(target: &str) -> ExitCode {
    let seed = env_u64("FUZZ_SEED", 1);
    let start = env_u64("FUZZ_START", 0);
    let end = env_u64("FUZZ_END", 0);
    let trace = env_u64("FUZZ_TRACE", 0) == 1;
    let mut ctx = targets::Context::new(target);
    let mut accepted = 0u64;
    for k in start..end {
        if trace {
            eprintln!("fuzz-input {k}");
        }
        let t0 = Instant::now();
        let outcome =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| ctx.run_one(seed, k)));
        let took = t0.elapsed().as_secs_f64();
        match outcome {
            Ok(Ok(true)) => accepted += 1,
            Ok(Ok(false)) => {}
            Ok(Err(why)) => {
                eprintln!("fuzz-input {k}\n{target} input {k}: {why}");
                return ExitCode::FAILURE;
            }
            Err(_) => {
                eprintln!("fuzz-input {k}\n{target} input {k}: panicked");
                return ExitCode::FAILURE;
            }
        }
        if took > ctx.time_limit_s() {
            eprintln!(
                "fuzz-input {k}\n{target} input {k}: took {took:.1} s, over the {} s limit",
                ctx.time_limit_s()
            );
            return ExitCode::FAILURE;
        }
    }
    eprintln!("fuzz-stats {accepted} {}", end - start - accepted);
    ExitCode::SUCCESS
}
