//! The workspace's architecture, asserted from `cargo metadata` and the
//! sources rather than trusted to review:
//!
//! - `model` is the leaf: it depends on none of `sim`, `pipeline`, `validate`;
//! - `sim` depends on `model` and never on `pipeline` or `validate`;
//! - `pipeline` depends on `model` and never on `sim` or `validate`;
//! - `validate` is the only library crate that depends on both `sim` and
//!   `pipeline`; the root package `spreadcam` (the binary) may depend on all;
//! - the measurement never reads a scenario or a truth file: nothing in
//!   `pipeline/src` names `truth.json`, `Scenario` or `sim::`.
//!
//! "Depends" counts every kind of dependency (normal, dev and build), and
//! the forbidden ones also transitively through other workspace crates. The
//! checks are plain functions of the metadata and of source text, each
//! tested on small hand-written inputs that break the rule, so that a check
//! that could never fail would fail here.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

/// The root package, which may depend on every crate.
const ROOT: &str = "spreadcam";

/// For each layered crate: what it must depend on directly, and what it must
/// never reach, by any kind of dependency, directly or through others.
const LAYERS: &[(&str, &[&str], &[&str])] = &[
    ("model", &[], &["sim", "pipeline", "validate"]),
    ("sim", &["model"], &["pipeline", "validate"]),
    ("pipeline", &["model"], &["sim", "validate"]),
    // The spread pattern is predicted on the measurement side.
    ("spread", &["model"], &["sim", "pipeline", "validate"]),
    ("validate", &["model", "sim", "pipeline"], &[]),
];

/// What the pipeline's sources must never name: the measurement sees an
/// image and a rig file, never the scenario or the truth behind them.
const PIPELINE_MUST_NOT_NAME: &[&str] = &["truth.json", "Scenario", "sim::"];

/// One workspace package as `cargo metadata` describes it.
struct Package {
    /// Direct dependencies by name, with their kinds ("normal", "dev", "build").
    deps: BTreeMap<String, BTreeSet<String>>,
    /// Whether the package has a library target.
    is_lib: bool,
}

fn packages(metadata: &Value) -> BTreeMap<String, Package> {
    let mut out = BTreeMap::new();
    for p in metadata["packages"].as_array().into_iter().flatten() {
        let name = p["name"].as_str().unwrap_or_default().to_string();
        let mut deps: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
        for d in p["dependencies"].as_array().into_iter().flatten() {
            let kind = d["kind"].as_str().unwrap_or("normal").to_string();
            deps.entry(d["name"].as_str().unwrap_or_default().to_string())
                .or_default()
                .insert(kind);
        }
        let is_lib = p["targets"].as_array().into_iter().flatten().any(|t| {
            t["kind"]
                .as_array()
                .into_iter()
                .flatten()
                .any(|k| matches!(k.as_str(), Some("lib" | "rlib" | "dylib" | "proc-macro")))
        });
        out.insert(name, Package { deps, is_lib });
    }
    out
}

/// The path by which `from` reaches `to` through workspace packages (any
/// kind of dependency), e.g. `["pipeline", "helper", "sim"]`.
fn path_to(pkgs: &BTreeMap<String, Package>, from: &str, to: &str) -> Option<Vec<String>> {
    // Breadth first, remembering each package's predecessor.
    let mut seen: BTreeMap<String, String> = BTreeMap::new();
    let mut queue = std::collections::VecDeque::from([from.to_string()]);
    while let Some(p) = queue.pop_front() {
        let Some(pkg) = pkgs.get(&p) else { continue };
        for d in pkg.deps.keys() {
            if d == from || seen.contains_key(d) {
                continue;
            }
            seen.insert(d.clone(), p.clone());
            if d == to {
                let mut path = vec![to.to_string()];
                while let Some(prev) = seen.get(path.last().unwrap()) {
                    path.push(prev.clone());
                    if prev == from {
                        break;
                    }
                }
                path.reverse();
                return Some(path);
            }
            queue.push_back(d.clone());
        }
    }
    None
}

/// Every rule of the architecture that `metadata` (the JSON of `cargo
/// metadata --format-version 1 --no-deps`) breaks, one sentence each; empty
/// when the architecture holds.
fn violations(metadata: &Value) -> Vec<String> {
    let pkgs = packages(metadata);
    let mut out = Vec::new();
    for (name, required, forbidden) in LAYERS {
        let Some(pkg) = pkgs.get(*name) else {
            out.push(format!("package {name} is missing from the workspace"));
            continue;
        };
        for r in *required {
            if !pkg.deps.get(*r).is_some_and(|k| k.contains("normal")) {
                out.push(format!("{name} must depend on {r}"));
            }
        }
        for f in *forbidden {
            if let Some(kinds) = pkg.deps.get(*f) {
                let kinds: Vec<&str> = kinds.iter().map(String::as_str).collect();
                out.push(format!(
                    "{name} must not depend on {f} (a {} dependency)",
                    kinds.join("/")
                ));
            } else if let Some(path) = path_to(&pkgs, name, f) {
                out.push(format!(
                    "{name} must not depend on {f} (through {})",
                    path.join(" → ")
                ));
            }
        }
    }
    for (name, pkg) in &pkgs {
        let both = pkg.deps.contains_key("sim") && pkg.deps.contains_key("pipeline");
        if both && pkg.is_lib && name != "validate" && name != ROOT {
            out.push(format!(
                "{name} depends on both sim and pipeline: only validate may"
            ));
        }
    }
    out
}

/// The forbidden names that `text` mentions.
fn forbidden_mentions<'a>(text: &str, names: &[&'a str]) -> Vec<&'a str> {
    names.iter().copied().filter(|n| text.contains(n)).collect()
}

/// Every file under `dir`, sorted.
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display())) {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

fn workspace() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn cargo_metadata() -> Value {
    let o = Command::new(env!("CARGO"))
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(workspace())
        .output()
        .expect("cargo runs");
    assert!(
        o.status.success(),
        "cargo metadata failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).expect("cargo metadata prints JSON")
}

#[test]
fn the_workspace_keeps_its_layers() {
    let metadata = cargo_metadata();
    let names: BTreeSet<&str> = metadata["packages"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|p| p["name"].as_str())
        .collect();
    // The metadata is the workspace's, not an empty or foreign document.
    for n in ["model", "sim", "pipeline", "spread", "validate", ROOT] {
        assert!(names.contains(n), "no package {n} in {names:?}");
    }
    let v = violations(&metadata);
    assert!(v.is_empty(), "architecture broken:\n{}", v.join("\n"));
}

#[test]
fn the_pipeline_never_reads_a_scenario_or_the_truth() {
    let pkgs = packages(&cargo_metadata());
    assert!(
        path_to(&pkgs, "pipeline", "sim").is_none(),
        "pipeline reaches sim"
    );
    let src = workspace().join("pipeline").join("src");
    let files = files_under(&src);
    assert!(
        files.iter().any(|p| p.ends_with("lib.rs")),
        "no pipeline sources under {}",
        src.display()
    );
    for p in files {
        let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        let found = forbidden_mentions(&text, PIPELINE_MUST_NOT_NAME);
        assert!(found.is_empty(), "{} mentions {found:?}", p.display());
    }
}

/// A dependency in a hand-written document: `(name, kind)`.
type Dep<'a> = (&'a str, &'a str);
/// A package in a hand-written document: name, whether it is a library, and
/// its dependencies.
type Pkg<'a> = (&'a str, bool, Vec<Dep<'a>>);

/// A small metadata document in `cargo metadata`'s shape, the kind "normal"
/// written as JSON null as cargo does.
fn doc(pkgs: &[Pkg]) -> Value {
    let packages: Vec<Value> = pkgs
        .iter()
        .map(|(name, lib, deps)| {
            let deps: Vec<Value> = deps
                .iter()
                .map(|(d, kind)| {
                    let kind = if *kind == N {
                        Value::Null
                    } else {
                        Value::from(*kind)
                    };
                    serde_json::json!({ "name": d, "kind": kind })
                })
                .collect();
            let kind = if *lib { "lib" } else { "bin" };
            serde_json::json!({
                "name": name,
                "dependencies": deps,
                "targets": [{ "kind": [kind] }],
            })
        })
        .collect();
    serde_json::json!({ "packages": packages })
}

const N: &str = "normal";

/// The intended workspace, with `extra` dependencies added to one package.
fn workspace_doc(extra: (&str, &[Dep])) -> Value {
    let mut pkgs: [Pkg; 6] = [
        ("model", true, vec![("serde", N)]),
        ("sim", true, vec![("model", N), ("rand", N)]),
        ("pipeline", true, vec![("model", N), ("approx", "dev")]),
        ("spread", true, vec![("model", N)]),
        (
            "validate",
            true,
            vec![("model", N), ("sim", N), ("pipeline", N)],
        ),
        (
            ROOT,
            false,
            vec![("model", N), ("sim", N), ("pipeline", N), ("validate", N)],
        ),
    ];
    for (name, _, deps) in &mut pkgs {
        if *name == extra.0 {
            deps.extend_from_slice(extra.1);
        }
    }
    doc(&pkgs)
}

#[test]
fn the_intended_workspace_has_no_violation() {
    assert_eq!(
        violations(&workspace_doc(("none", &[]))),
        Vec::<String>::new()
    );
}

#[test]
fn sim_depending_on_pipeline_is_reported_whatever_the_kind() {
    for kind in [N, "dev", "build"] {
        let v = violations(&workspace_doc(("sim", &[("pipeline", kind)])));
        assert_eq!(v.len(), 1, "{kind}: {v:?}");
        assert!(v[0].starts_with("sim must not depend on pipeline"), "{v:?}");
        assert!(v[0].contains(kind), "{v:?}");
    }
}

#[test]
fn pipeline_depending_on_sim_is_reported() {
    let v = violations(&workspace_doc(("pipeline", &[("sim", "dev")])));
    assert_eq!(
        v,
        vec!["pipeline must not depend on sim (a dev dependency)".to_string()]
    );
    let v = violations(&workspace_doc(("pipeline", &[("validate", N)])));
    // validate brings sim along: both are reported.
    assert!(v.contains(&"pipeline must not depend on validate (a normal dependency)".to_string()));
    assert!(
        v.contains(
            &"pipeline must not depend on sim (through pipeline → validate → sim)".to_string()
        ),
        "{v:?}"
    );
}

#[test]
fn model_depending_on_anything_above_it_is_reported() {
    let v = violations(&workspace_doc(("model", &[("sim", "build")])));
    assert!(
        v.contains(&"model must not depend on sim (a build dependency)".to_string()),
        "{v:?}"
    );
}

#[test]
fn a_missing_model_dependency_is_reported() {
    let mut d = workspace_doc(("none", &[]));
    // Drop sim's dependency on model.
    d["packages"][1]["dependencies"] = serde_json::json!([{ "name": "rand", "kind": null }]);
    assert_eq!(violations(&d), vec!["sim must depend on model".to_string()]);
}

#[test]
fn a_second_library_on_both_sides_is_reported_but_not_a_binary() {
    let mut d = workspace_doc(("none", &[]));
    let both = |name: &str, lib: bool| {
        doc(&[(name, lib, vec![("sim", N), ("pipeline", N)])])["packages"][0].clone()
    };
    d["packages"]
        .as_array_mut()
        .unwrap()
        .push(both("report-tool", true));
    d["packages"]
        .as_array_mut()
        .unwrap()
        .push(both("demo-bin", false));
    assert_eq!(
        violations(&d),
        vec!["report-tool depends on both sim and pipeline: only validate may".to_string()]
    );
}

#[test]
fn a_path_through_another_crate_is_found() {
    let d = doc(&[
        ("model", true, vec![]),
        ("helper", true, vec![("model", N), ("sim", "dev")]),
        ("sim", true, vec![("model", N)]),
        ("pipeline", true, vec![("model", N), ("helper", N)]),
        ("spread", true, vec![("model", N)]),
        (
            "validate",
            true,
            vec![("model", N), ("sim", N), ("pipeline", N)],
        ),
    ]);
    let pkgs = packages(&d);
    assert_eq!(
        path_to(&pkgs, "pipeline", "sim"),
        Some(vec!["pipeline".into(), "helper".into(), "sim".into()])
    );
    assert_eq!(path_to(&pkgs, "sim", "pipeline"), None);
    assert_eq!(
        violations(&d),
        vec!["pipeline must not depend on sim (through pipeline → helper → sim)".to_string()]
    );
}

#[test]
fn forbidden_mentions_are_found() {
    let text = "//! reads the rig\nuse sim::scenario::Scenario;\nlet t = \"truth.json\";\n";
    assert_eq!(
        forbidden_mentions(text, PIPELINE_MUST_NOT_NAME),
        vec!["truth.json", "Scenario", "sim::"]
    );
    assert!(forbidden_mentions("use model::rig::Rig;", PIPELINE_MUST_NOT_NAME).is_empty());
}
