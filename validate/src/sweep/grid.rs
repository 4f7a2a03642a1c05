//! The grid of a sweep: the sweep file, its axes, the cases (row-major, the
//! last axis fastest) and their seeds, and each case's scenario text.

use std::path::Path;

use model::limits::check_closed;
use model::seed::splitmix64;
use serde::{Deserialize, Serialize};

use crate::error::Error;

/// Most exposures a case may ask for.
const MAX_IMAGES: usize = 1000;
/// Most cases a grid may hold.
const MAX_CASES: usize = 100_000;
/// Most points a `linspace` axis may hold.
const MAX_LINSPACE: usize = 10_000;

/// One axis of the grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    /// Dotted path of a scenario field, e.g. `disc.speed_rpm`.
    pub field: String,
    /// Explicit values.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub values: Option<Vec<f64>>,
    /// `[from, to, count]`, evenly spaced and inclusive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub linspace: Option<(f64, f64, usize)>,
}

impl Axis {
    /// The axis values.
    pub fn points(&self) -> Result<Vec<f64>, Error> {
        match (&self.values, &self.linspace) {
            (Some(v), None) if !v.is_empty() => Ok(v.clone()),
            (None, Some((a, b, n))) if *n >= 1 && *n <= MAX_LINSPACE => Ok(if *n == 1 {
                vec![*a]
            } else {
                (0..*n)
                    .map(|i| a + (b - a) * i as f64 / (*n - 1) as f64)
                    .collect()
            }),
            _ => Err(Error::Sweep(format!(
                "axis {}: give exactly one of `values` (non-empty) or `linspace = [from, to, count]` (count 1 to {MAX_LINSPACE})",
                self.field
            ))),
        }
    }
}

/// A sweep file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Base scenario file, relative to the sweep file.
    pub base: String,
    /// Exposures per case.
    #[serde(default = "default_images")]
    pub images: usize,
    /// Seed from which every case's seed is derived.
    #[serde(default)]
    pub seed: u64,
    /// Frames of the scene without flow each case's angular flow is
    /// measured against (as `validate --reference-frames`; 0, the default,
    /// for none).
    #[serde(default)]
    pub reference_frames: usize,
    /// The grid's axes, in order.
    #[serde(rename = "axis")]
    pub axes: Vec<Axis>,
}

fn default_images() -> usize {
    3
}

/// One point of the grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Case {
    /// Row-major number of the case in the whole grid.
    pub index: usize,
    /// `(field, value)` for each axis, in axis order.
    pub values: Vec<(String, f64)>,
    /// The case's scenario seed.
    pub seed: u64,
}

/// A sweep loaded from its file, with the base scenario's text.
#[derive(Debug, Clone)]
pub struct Sweep {
    pub spec: SweepSpec,
    /// The base scenario as a TOML tree, to which each case's values are applied.
    pub base: toml::Table,
    pub cases: Vec<Case>,
}

/// The seed of case `index` (docs/model.md §12):
/// splitmix64(sweep seed ⊕ splitmix64(index)), so neighbouring cases get
/// unrelated seeds on every platform.
pub fn case_seed(sweep_seed: u64, index: usize) -> u64 {
    splitmix64(sweep_seed ^ splitmix64(index as u64))
}

/// The cases of the grid spanned by `points` (one list per axis of `axes`),
/// row-major: the last axis varies fastest.
fn grid_cases(axes: &[Axis], points: &[Vec<f64>], total: usize, seed: u64) -> Vec<Case> {
    let mut cases = Vec::with_capacity(total);
    for index in 0..total {
        let mut rem = index;
        let mut values = vec![(String::new(), 0.0); points.len()];
        for (k, p) in points.iter().enumerate().rev() {
            values[k] = (axes[k].field.clone(), p[rem % p.len()]);
            rem /= p.len();
        }
        cases.push(Case {
            index,
            values,
            seed: case_seed(seed, index),
        });
    }
    cases
}

impl Sweep {
    /// Reads a sweep file and its base scenario.
    pub fn load(path: &Path) -> Result<Sweep, Error> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let spec: SweepSpec =
            toml::from_str(&text).map_err(|e| Error::sweep_parse(path.display(), e))?;
        let base_path = path.parent().unwrap_or(Path::new(".")).join(&spec.base);
        let base_text =
            std::fs::read_to_string(&base_path).map_err(|e| Error::io(&base_path, e))?;
        Sweep::from_parts(spec, &base_text)
    }

    /// Builds a sweep from a spec and the base scenario's text.
    pub fn from_parts(spec: SweepSpec, base_text: &str) -> Result<Sweep, Error> {
        check_closed("images", spec.images as f64, 1.0, MAX_IMAGES as f64)?;
        check_closed(
            "reference_frames",
            spec.reference_frames as f64,
            0.0,
            crate::run::MAX_REFERENCE_FRAMES as f64,
        )?;
        if spec.axes.is_empty() {
            return Err(Error::Sweep("a sweep needs at least one [[axis]]".into()));
        }
        let base: toml::Table = toml::from_str(base_text)
            .map_err(|e| Error::sweep_parse(format!("base scenario {}", spec.base), e))?;
        let points: Vec<Vec<f64>> = spec
            .axes
            .iter()
            .map(Axis::points)
            .collect::<Result<_, _>>()?;
        let total: usize = points.iter().map(Vec::len).product();
        if total > MAX_CASES {
            return Err(Error::Sweep(format!(
                "the grid has {total} cases: allowed at most {MAX_CASES}"
            )));
        }
        check_fields(&base, &spec.axes, &points)?;
        let cases = grid_cases(&spec.axes, &points, total, spec.seed);
        Ok(Sweep { spec, base, cases })
    }

    /// The scenario text of one case: the base with the case's values and seed.
    pub fn case_scenario(&self, case: &Case) -> Result<String, Error> {
        let mut t = self.base.clone();
        for (field, v) in &case.values {
            set_dotted(&mut t, field, *v)?;
        }
        // TOML integers are i64: drop the top bit rather than wrap negative.
        t.insert("seed".into(), toml::Value::Integer((case.seed >> 1) as i64));
        toml::to_string(&t).map_err(Error::sweep_write)
    }

    /// A digest of the grid (FNV-1a over its JSON), so parts of different
    /// sweeps are never mixed.
    pub fn digest(&self) -> u64 {
        let text = serde_json::to_string(&(&self.spec, &self.cases)).unwrap_or_default();
        fnv1a(&text)
    }
}

/// FNV-1a of a text: the digest a journal's manifest keeps, so a resumed
/// run can tell its own records from another run's.
pub(crate) fn fnv1a(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Fails fast on an axis that names no scenario field (a typo such as
/// `disc.speed_rmp`) or a field of another type, instead of recording the
/// same error for every case: the base with the axis's first value set must
/// still deserialize as a scenario. Only the structure is checked here; a
/// value out of range is the case's own failure, recorded with the case.
/// A base that does not deserialize by itself is left to the cases to
/// report (every one fails with the base's error).
fn check_fields(base: &toml::Table, axes: &[Axis], points: &[Vec<f64>]) -> Result<(), Error> {
    let parses = |t: &toml::Table| {
        toml::to_string(t)
            .map_err(|e| e.to_string())
            .and_then(|text| {
                toml::from_str::<sim::scenario::Scenario>(&text)
                    .map(drop)
                    .map_err(|e| e.to_string())
            })
    };
    if parses(base).is_err() {
        return Ok(());
    }
    for (axis, p) in axes.iter().zip(points) {
        let mut t = base.clone();
        set_dotted(&mut t, &axis.field, p[0])?;
        if let Err(e) = parses(&t) {
            // TOML's message ends with the reason, after a quote of the
            // offending line (which is the axis's own, not the user's file).
            let why = e.lines().rfind(|l| !l.trim().is_empty()).unwrap_or(&e);
            return Err(Error::Sweep(format!(
                "axis {}: the scenario has no such numeric field: {}",
                axis.field,
                why.trim()
            )));
        }
    }
    Ok(())
}

/// Sets `a.b.c = v` in a TOML tree, keeping the value's integer type when
/// the base had an integer there.
fn set_dotted(t: &mut toml::Table, field: &str, v: f64) -> Result<(), Error> {
    let parts: Vec<&str> = field.split('.').collect();
    let mut cur = t;
    for p in &parts[..parts.len() - 1] {
        let entry = cur
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = entry.as_table_mut().ok_or_else(|| {
            Error::Sweep(format!(
                "axis {field}: `{p}` is not a table in the base scenario"
            ))
        })?;
    }
    let last = parts[parts.len() - 1];
    let value = match cur.get(last) {
        Some(toml::Value::Integer(_)) if v.fract() == 0.0 => toml::Value::Integer(v as i64),
        _ => toml::Value::Float(v),
    };
    cur.insert(last.to_string(), value);
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) const BASE: &str =
        "seed = 1\n[disc]\nspeed_rpm = 800.0\ncone_angle_deg = 10.7\nvanes = 4\n";

    pub(crate) fn spec() -> SweepSpec {
        toml::from_str(
            r#"
base = "x.toml"
images = 2
seed = 9
[[axis]]
field = "disc.speed_rpm"
values = [500.0, 1000.0]
[[axis]]
field = "disc.cone_angle_deg"
linspace = [0.0, 20.0, 3]
"#,
        )
        .unwrap()
    }

    /// Vigna's splitmix64.c, written out: the state advanced by the golden
    /// gamma, then mixed.
    fn reference_splitmix64(x: u64) -> u64 {
        let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Every sweep file shipped in `scenarios/` loads, and each of its
    /// cases is a valid scenario with a valid rig: a shipped sweep whose
    /// values leave a field's range (a ring past the image, a speed past
    /// its bound) would otherwise fail case by case at run time.
    #[test]
    fn every_shipped_sweep_has_valid_cases() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        let mut sweeps = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            if !(name.starts_with("sweep-") && name.ends_with(".toml")) {
                continue;
            }
            let sweep = Sweep::load(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
            for case in &sweep.cases {
                let text = sweep.case_scenario(case).unwrap();
                let sc = sim::scenario::Scenario::from_toml_str(&text)
                    .unwrap_or_else(|e| panic!("{name}, case {}: {e}", case.index));
                sim::render::camera::rig_for_pose(&sc, sim::render::camera::RigPose::Nominal)
                    .unwrap_or_else(|e| panic!("{name}, case {}: {e}", case.index));
            }
            sweeps += 1;
        }
        assert!(
            sweeps >= 5,
            "{sweeps} sweep files found in {}",
            dir.display()
        );
    }

    #[test]
    fn grid_is_row_major_and_seeds_are_distinct() {
        let s = Sweep::from_parts(spec(), BASE).unwrap();
        assert_eq!(s.cases.len(), 6);
        assert_eq!(s.cases[0].values[0].1, 500.0);
        assert_eq!(s.cases[0].values[1].1, 0.0);
        assert_eq!(s.cases[1].values[1].1, 10.0);
        assert_eq!(s.cases[3].values[0].1, 1000.0);
        assert_eq!(s.cases[5].values[1].1, 20.0);
        let mut seeds: Vec<u64> = s.cases.iter().map(|c| c.seed).collect();
        seeds.sort();
        seeds.dedup();
        assert_eq!(seeds.len(), 6);
        let text = s.case_scenario(&s.cases[4]).unwrap();
        let t: toml::Table = toml::from_str(&text).unwrap();
        assert_eq!(t["disc"]["speed_rpm"].as_float(), Some(1000.0));
        assert_eq!(t["disc"]["cone_angle_deg"].as_float(), Some(10.0));
        assert_eq!(t["disc"]["vanes"].as_integer(), Some(4));
        assert_eq!(
            t["seed"].as_integer(),
            Some((s.cases[4].seed >> 1) as i64),
            "the scenario gets the case seed without its top bit"
        );
    }

    #[test]
    fn case_seeds_follow_the_documented_formula() {
        // Vigna's first output from state 0, then the formula of
        // docs/model.md §12 against the plain reference implementation.
        assert_eq!(reference_splitmix64(0), 0xE220_A839_7B1D_CDAF);
        let s = Sweep::from_parts(spec(), BASE).unwrap();
        for c in &s.cases {
            let want = reference_splitmix64(9 ^ reference_splitmix64(c.index as u64));
            assert_eq!(c.seed, want, "case {}", c.index);
        }
    }

    #[test]
    fn an_axis_naming_no_scenario_field_fails_before_any_case() {
        let base = include_str!("../../../scenarios/paper-concave-kcl.toml");
        let with_field = |field: &str, values: &str| -> SweepSpec {
            toml::from_str(&format!(
                "base = \"x.toml\"\n[[axis]]\nfield = \"{field}\"\nvalues = {values}\n"
            ))
            .unwrap()
        };
        let e = Sweep::from_parts(with_field("disc.speed_rmp", "[700.0]"), base)
            .unwrap_err()
            .to_string();
        assert!(e.contains("axis disc.speed_rmp"), "{e}");
        assert!(e.contains("unknown field `speed_rmp`"), "{e}");
        // A whole section that does not exist, and a field used as a table.
        for field in ["dsic.speed_rpm", "disc.speed_rpm.x"] {
            let e = Sweep::from_parts(with_field(field, "[1.0]"), base).unwrap_err();
            assert!(e.to_string().contains(field), "{e}");
        }
        // A real field with values out of range is the cases' business.
        let s = Sweep::from_parts(with_field("disc.speed_rpm", "[-5.0, 800.0]"), base).unwrap();
        assert_eq!(s.cases.len(), 2);
        // So is a field absent from the base file but known to the scenario.
        Sweep::from_parts(with_field("flight.max_radius_m", "[1.2]"), base).unwrap();
        // A whole section absent from it too: the examined ring, which
        // the case's scenario then gives its rig.
        let s =
            Sweep::from_parts(with_field("measurement.ring_inner_px", "[600.0]"), base).unwrap();
        let case =
            sim::scenario::Scenario::from_toml_str(&s.case_scenario(&s.cases[0]).unwrap()).unwrap();
        let rig = sim::render::rig_for(&case).unwrap();
        assert_eq!(rig.measurement.ring_inner_px, Some(600.0));
    }

    #[test]
    fn bad_axes_are_refused() {
        let mut sp = spec();
        sp.axes[0].values = None;
        assert!(Sweep::from_parts(sp, BASE).is_err());
        let mut sp = spec();
        sp.images = 0;
        let e = Sweep::from_parts(sp, BASE).unwrap_err().to_string();
        assert_eq!(e, "images = 0 is out of range: allowed [1, 1000]");
        // No reference frames unless asked; more than validate's bound refused.
        assert_eq!(spec().reference_frames, 0);
        let mut sp = spec();
        sp.reference_frames = 65;
        let e = Sweep::from_parts(sp, BASE).unwrap_err().to_string();
        assert_eq!(e, "reference_frames = 65 is out of range: allowed [0, 64]");
    }
}
