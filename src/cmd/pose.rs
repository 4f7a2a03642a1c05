//! `spreadcam pose POINTS.csv --rig RIG --out RIG2 [--report pose.json]`:
//! the camera's pose from marks of known position (`pipeline::pose`),
//! written as the input rig with `camera.rvec`/`camera.tvec` set and the
//! disc centre's pixel and the camera height replaced by what the pose
//! implies. The fit's quality (reprojection RMS and largest residual, the
//! standard errors) heads the rig file as comments, is printed, and with
//! `--report` is also written as JSON.
//!
//! POINTS.csv: a header naming the five columns `x_m,y_m,z_m,u_px,v_px`
//! (any order), then one mark a line: its disc-frame position in metres
//! and its raw (recorded) pixel. Blank lines and lines starting with `#`
//! are skipped.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use model::pose::Pose;
use model::rig::Rig;
use pipeline::pose::{Estimate, Mark, PoseFit, solve_pose};
use serde_json::json;

use crate::outset;

/// The columns of a points file, in the order [`Mark::new`] takes them.
pub const POINT_COLUMNS: [&str; 5] = ["x_m", "y_m", "z_m", "u_px", "v_px"];

pub fn run(points: &Path, rig_path: &Path, out: &Path, report: Option<&Path>) -> Result<ExitCode> {
    outset::check_listed(rig_path).context("--rig")?;
    let mut rig = Rig::load(rig_path).context("reading the rig file")?;
    let text =
        std::fs::read_to_string(points).with_context(|| format!("reading {}", points.display()))?;
    let marks = parse_points(&text).with_context(|| points.display().to_string())?;
    let fit = solve_pose(&rig.lens(), &marks).with_context(|| points.display().to_string())?;
    set_pose(&mut rig, &fit.pose).context("the solved pose")?;
    let quality = quality_lines(&fit, marks.len());
    let mut file = String::new();
    file.push_str(&format!(
        "# spreadcam pose {} --rig {}\n",
        points.display(),
        rig_path.display()
    ));
    for line in &quality {
        file.push_str(&format!("# {line}\n"));
    }
    file.push('\n');
    file.push_str(&rig.to_toml_string());
    // What is written must read back as the rig it is.
    Rig::from_toml_str(&file).context("the rig with its pose")?;
    model::io::write_atomic(out, file.as_bytes())?;
    if let Some(path) = report {
        let json = serde_json::to_vec_pretty(&report_json(&fit, &marks))?;
        model::io::write_atomic(path, &json)?;
    }
    for line in &quality {
        println!("{line}");
    }
    println!("→ {}", out.display());
    Ok(ExitCode::SUCCESS)
}

/// Sets a rig's pose and the two fields that follow from it: the disc
/// centre's raw pixel (the axle point `(0, 0, 0)` through the real camera,
/// distortion included) and the optical centre's height `C.z`.
pub fn set_pose(rig: &mut Rig, pose: &Pose) -> Result<()> {
    // The rig derives the disc centre and the height from the pose (the
    // one place that relation lives) and validates the result.
    *rig = rig.with_pose(*pose)?;
    Ok(())
}

/// The marks of a points file; errors name the line and the column.
pub fn parse_points(text: &str) -> Result<Vec<Mark>> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((hline, header)) = lines.next() else {
        bail!("no header: expected {}", POINT_COLUMNS.join(","));
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut index = [0usize; 5];
    for (k, col) in POINT_COLUMNS.iter().enumerate() {
        match names.iter().position(|n| n == col) {
            Some(i) => index[k] = i,
            None => bail!(
                "line {hline}: the header lacks column {col} (expected {})",
                POINT_COLUMNS.join(",")
            ),
        }
    }
    if let Some(extra) = names.iter().find(|n| !POINT_COLUMNS.contains(n)) {
        bail!(
            "line {hline}: unexpected column {extra:?} (expected {})",
            POINT_COLUMNS.join(",")
        );
    }
    if names.len() != POINT_COLUMNS.len() {
        bail!("line {hline}: a column is named twice in {header:?}");
    }
    let mut marks = Vec::new();
    for (line, l) in lines {
        let fields: Vec<&str> = l.split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            bail!(
                "line {line}: {} values, expected {}",
                fields.len(),
                names.len()
            );
        }
        let mut v = [0.0; 5];
        for (k, col) in POINT_COLUMNS.iter().enumerate() {
            let s = fields[index[k]];
            let x: f64 = s
                .parse()
                .map_err(|_| anyhow::anyhow!("line {line}, column {col}: {s:?} is not a number"))?;
            if !x.is_finite() {
                bail!("line {line}, column {col}: {s} is not finite");
            }
            v[k] = x;
        }
        if marks.len() == pipeline::pose::MAX_MARKS {
            bail!("line {line}: more than {} marks", pipeline::pose::MAX_MARKS);
        }
        marks.push(Mark::new(v[0], v[1], v[2], v[3], v[4]));
    }
    Ok(marks)
}

fn pm(e: &Estimate, digits: usize) -> String {
    format!("{:.*} ± {:.*}", digits, e.value, digits, e.sd)
}

/// The fit's quality as lines of text (the rig file's comments, stdout).
fn quality_lines(fit: &PoseFit, n: usize) -> Vec<String> {
    let d = &fit.derived;
    let (rsd, tsd) = fit.sd();
    let v3 = |a: [f64; 3], digits: usize| {
        format!(
            "[{:.*}, {:.*}, {:.*}]",
            digits, a[0], digits, a[1], digits, a[2]
        )
    };
    vec![
        format!(
            "camera pose from {n} marks: reprojection RMS {:.3} px, max {:.3} px (σ {:.3} px)",
            fit.rms_px, fit.max_px, fit.sigma_px
        ),
        format!("rvec = {} rad, sd {} rad", v3(fit.pose.rvec, 6), v3(rsd, 6)),
        format!("tvec = {} m, sd {} m", v3(fit.pose.tvec, 5), v3(tsd, 5)),
        format!(
            "tilt {}° (about disc x {}°, about disc y {}°), roll {}°",
            pm(&d.tilt_deg, 4),
            pm(&d.tilt_x_deg, 4),
            pm(&d.tilt_y_deg, 4),
            pm(&d.roll_deg, 4)
        ),
        format!(
            "optical centre x {} m, y {} m, height above the ejection plane {} m",
            pm(&d.centre_m[0], 5),
            pm(&d.centre_m[1], 5),
            pm(&d.centre_m[2], 5)
        ),
        format!(
            "disc centre pixel u {} px, v {} px",
            pm(&d.center_px[0], 3),
            pm(&d.center_px[1], 3)
        ),
    ]
}

/// `--report`: the fit, machine-readable.
fn report_json(fit: &PoseFit, marks: &[Mark]) -> serde_json::Value {
    let d = &fit.derived;
    let (rsd, tsd) = fit.sd();
    let residuals: Vec<_> = marks
        .iter()
        .zip(&fit.residuals_px)
        .map(|(m, r)| {
            json!({
                "x_m": m.disc_m.x, "y_m": m.disc_m.y, "z_m": m.disc_m.z,
                "u_px": m.raw.0.x, "v_px": m.raw.0.y,
                "du_px": r[0], "dv_px": r[1], "residual_px": r[0].hypot(r[1]),
            })
        })
        .collect();
    json!({
        "marks": marks.len(),
        "rvec": fit.pose.rvec,
        "rvec_sd": rsd,
        "tvec": fit.pose.tvec,
        "tvec_sd": tsd,
        "tilt_deg": d.tilt_deg,
        "tilt_x_deg": d.tilt_x_deg,
        "tilt_y_deg": d.tilt_y_deg,
        "roll_deg": d.roll_deg,
        "centre_m": d.centre_m,
        "height_above_ejection_plane_m": d.centre_m[2],
        "center_px": d.center_px,
        "reprojection_rms_px": fit.rms_px,
        "reprojection_max_px": fit.max_px,
        "sigma_px": fit.sigma_px,
        "start": fit.start,
        "iterations": fit.iterations,
        "residuals": residuals,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_files_parse_and_bad_ones_name_line_and_column() {
        let ok = "# marks\nu_px, v_px, x_m,y_m,z_m\n\n10, 20, 0.1, 0.2, 0.0\n11,21,0.3,-0.2,0.05\n";
        let m = parse_points(ok).unwrap();
        assert_eq!(m.len(), 2);
        assert_eq!(m[1].disc_m.z, 0.05);
        assert_eq!(m[1].raw.0.x, 11.0);
        let cases = [
            ("x_m,y_m,z_m,u_px\n1,2,3,4\n", "lacks column v_px"),
            (
                "x_m,y_m,z_m,u_px,v_px,w\n1,2,3,4,5,6\n",
                "unexpected column \"w\"",
            ),
            ("x_m,y_m,z_m,u_px,v_px\n1,2,3,4\n", "line 2: 4 values"),
            (
                "x_m,y_m,z_m,u_px,v_px\n1,2,3,4,5\n1,2,abc,4,5\n",
                "line 3, column z_m",
            ),
            (
                "x_m,y_m,z_m,u_px,v_px\n1,2,3,NaN,5\n",
                "line 2, column u_px",
            ),
            (
                "x_m,y_m,z_m,u_px,v_px\n1,2,3,4,inf\n",
                "line 2, column v_px",
            ),
            ("", "no header"),
        ];
        for (text, want) in cases {
            let err = format!("{:#}", parse_points(text).unwrap_err());
            assert!(err.contains(want), "{text:?}: {err}");
        }
    }
}
