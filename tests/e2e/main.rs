//! End-to-end tests of the `spreadcam` binary: one test binary, one module
//! per subcommand, and one for the workspace's architecture.

mod architecture;
mod budget;
mod determinism;
mod exit_codes;
mod measure;
mod outsets;
mod pose;
mod render;
mod simulate;
mod spread;
mod trays;
mod validate;

use std::path::{Path, PathBuf};

/// A shipped scenario with its camera shrunk to `size × size` pixels of the
/// same field of view, written into `dir`; `camera` may override more fields.
pub(crate) fn small_scenario(
    dir: &Path,
    name: &str,
    size: u32,
    camera: &[(&str, toml::Value)],
) -> PathBuf {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name);
    let mut table: toml::Table = std::fs::read_to_string(path).unwrap().parse().unwrap();
    let cam = table
        .entry("camera")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        .as_table_mut()
        .unwrap();
    cam.insert("width_px".into(), (size as i64).into());
    cam.insert("height_px".into(), (size as i64).into());
    cam.insert("pixel_pitch_m".into(), (9e-6 * 1008.0 / size as f64).into());
    for (k, v) in camera {
        cam.insert((*k).into(), v.clone());
    }
    let out = dir.join(format!("small-{name}"));
    std::fs::write(&out, toml::to_string(&table).unwrap()).unwrap();
    out
}
