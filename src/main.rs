//! `spreadcam`: simulate, render, measure and validate single-image outlet
//! velocity measurement for centrifugal spreaders.
//!
//! The binary is the one package that uses every crate: `simulate` and
//! `render` call `sim`, `measure` calls `pipeline` with an image and a rig
//! file only, and `validate`, `check`, `sweep` and `merge` call `validate`,
//! which joins the two (the layering is asserted by `tests/e2e/architecture.rs`).
//! Each subcommand lives in `src/cmd/`, writes its `--out` directory as one
//! whole set (`outset`) and returns its exit code: 0 when the whole job was
//! done; 1 on an error (printed with its causes) or when `check` finds a
//! failing check; 2 for a command line clap refuses; 3 for a partial result
//! (a sweep with failed cases, a merge missing shards), unless
//! `--allow-partial`.

#![forbid(unsafe_code)]

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;
mod outset;

#[derive(Parser)]
#[command(name = "spreadcam", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Integrate the granules of a scenario and write DIR/truth.json.
    Simulate {
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Render motion-blurred exposures, the rig file and the truth.
    Render {
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Number of independent exposures.
        #[arg(long, default_value_t = 1)]
        images: usize,
        /// The pose the rig file states: `nominal` (straight down, as a user
        /// would write it without measuring the pose) or `exact` (the
        /// simulated camera's rvec/tvec).
        #[arg(long, value_enum, default_value_t = cmd::render::RigPoseArg::Nominal)]
        rig_pose: cmd::render::RigPoseArg,
        /// Also write this many frames of the scene without flow (0 to
        /// 64; no granules, no dust, their own noise):
        /// `reference-000.png` …, for `measure` and `spread --background`.
        #[arg(long, default_value_t = 0)]
        reference_frames: usize,
    },
    /// Measure outlet velocities from one image and a rig file.
    Measure {
        /// Image file (8- or 16-bit grayscale PNG or TIFF).
        image: PathBuf,
        /// Rig (calibration) file (TOML).
        #[arg(long)]
        rig: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Keep the Hough-only lines (the paper's fast variant).
        #[arg(long)]
        no_refine: bool,
        /// The paths are straight (a rope, a thread): no correction for
        /// gravity's bend (docs/model.md §18).
        #[arg(long)]
        straight: bool,
        /// Keep the `ambiguous` lines in trajectories.csv (flagged in its
        /// `quality` column); the summary's statistics stay the `ok` ones'.
        #[arg(long)]
        all: bool,
        /// A frame of the same scene without flow (same camera, lighting
        /// and exposure; repeat to average several): flow.csv's light is
        /// taken against it. Take one under even lighting (README).
        #[arg(long = "background")]
        backgrounds: Vec<PathBuf>,
    },
    /// Predict the spread pattern (tray test, CV, working width) from
    /// images or `measure` output directories.
    Spread {
        /// Image files or `measure` output directories.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// Rig (calibration) file (TOML).
        #[arg(long)]
        rig: PathBuf,
        /// The spreading run: material, mass flow, field, trays (TOML).
        #[arg(long)]
        spread: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// A frame of the same scene without flow, for the images' angular
        /// flow (as `measure --background`; repeat to average several).
        #[arg(long = "background")]
        backgrounds: Vec<PathBuf>,
        /// Also predict from N draws of the inputs with replacement (0 to
        /// 1000; each about as long as the prediction itself) and write the
        /// CV's and the working width's 90 % intervals over them
        /// (bootstrap.csv, spread.json `bootstrap`): how much the
        /// prediction owes to which exposures were taken.
        #[arg(long, default_value_t = 0)]
        bootstrap: usize,
    },
    /// Render, measure and compare with ground truth.
    Validate {
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Number of independent exposures.
        #[arg(long, default_value_t = 1)]
        images: usize,
        /// Index of the first exposure (0 to 10⁹): `--first-image 8
        /// --images 8` scores exposures 8–15, the set after the default
        /// run's, so that disjoint sets show how much a figure varies from
        /// one set of exposures to the next.
        #[arg(long, default_value_t = 0)]
        first_image: usize,
        /// Render this many frames of the scene without flow (0 to 64; no
        /// granules, no dust, their own noise) and measure the images'
        /// angular flow against their mean, as `spread --background` does.
        #[arg(long, default_value_t = 0)]
        reference_frames: usize,
        /// Also bootstrap the prediction from images over N draws of the
        /// exposures (0 to 1000, as `spread --bootstrap`) and score its 90 %
        /// intervals against the trays (report.json `spread.bootstrap`).
        #[arg(long, default_value_t = 0)]
        bootstrap: usize,
        /// Measure with this rig file instead of the one the scenario
        /// implies (the truth stays the scenario's, and so does the ring
        /// the detectable streaks are counted in: to examine another ring,
        /// set it in the scenario's `[measurement]`).
        #[arg(long)]
        rig: Option<PathBuf>,
        /// The pose the measurement's rig states: `nominal` or `exact` (see
        /// `render --rig-pose`).
        #[arg(long, value_enum, default_value_t = cmd::render::RigPoseArg::Nominal)]
        rig_pose: cmd::render::RigPoseArg,
        /// Hidden, for comparing figures: measure with the joint fit of
        /// overlapping streaks on (`true`) or off (`false`) instead of the
        /// default.
        #[arg(long, hide = true)]
        joint_fit: Option<bool>,
        /// Hidden, for comparing figures: measure with the twins of
        /// profiled lines (two streaks inside one ridge) on (`true`) or
        /// off (`false`) instead of the default.
        #[arg(long, hide = true)]
        twins: Option<bool>,
    },
    /// Run the built-in suite of the paper's checks.
    Check {
        /// Also write each check's reports here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print the table as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Run a parameter sweep.
    Sweep {
        /// Sweep file (TOML).
        sweep: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Run only part K of N of the grid (e.g. 2/8), or `auto`: the part
        /// of this task of a Slurm job array (SLURM_ARRAY_TASK_ID,
        /// SLURM_ARRAY_TASK_COUNT, SLURM_ARRAY_TASK_MIN).
        #[arg(long)]
        shard: Option<String>,
        /// Exit 0 even when some cases fail (the summary is still printed).
        #[arg(long)]
        allow_partial: bool,
    },
    /// The error budget of a rig: the sensitivity of the errors to each rig
    /// quantity, the tolerances, and the combined error of your
    /// uncertainties.
    Budget {
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Output directory (also the journal: an interrupted budget resumes).
        #[arg(long)]
        out: PathBuf,
        /// Budget file: [budget] one sd per quantity, [steps], [targets],
        /// [monte_carlo] (see README).
        #[arg(long)]
        uncertainties: Option<PathBuf>,
        /// Exposures rendered once and measured with every rig.
        #[arg(long, default_value_t = 4)]
        images: usize,
        /// Exit 0 even when some cases fail.
        #[arg(long)]
        allow_partial: bool,
    },
    /// The simulated tray test: DIR/trays.csv and DIR/trays.json.
    Trays {
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Granules thrown per disc (default: [trays] granules).
        #[arg(long, conflicts_with = "mass_kg")]
        granules: Option<usize>,
        /// Mass thrown per disc, kg (instead of a count).
        #[arg(long)]
        mass_kg: Option<f64>,
        /// Seed of the granules (default: the scenario's).
        #[arg(long)]
        seed: Option<u64>,
    },
    /// The camera's pose from marks of known position: the rig with its pose.
    Pose {
        /// Marks file (CSV: x_m,y_m,z_m,u_px,v_px).
        points: PathBuf,
        /// Rig (calibration) file (TOML) whose lens the marks were seen through.
        #[arg(long)]
        rig: PathBuf,
        /// The rig file to write, with camera.rvec/tvec and what they imply.
        #[arg(long)]
        out: PathBuf,
        /// Also write the fit as JSON here.
        #[arg(long)]
        report: Option<PathBuf>,
    },
    /// A rig file from an OpenCV calibration file and the disc's own TOML.
    Rig {
        /// OpenCV FileStorage calibration (YAML or JSON).
        #[arg(long)]
        opencv: PathBuf,
        /// TOML with [disc] and the physical [camera] fields.
        #[arg(long)]
        disc: PathBuf,
        /// The rig file to write.
        #[arg(long)]
        out: PathBuf,
    },
    /// Join the sweep.csv files of several shards.
    Merge {
        /// Shard output directories.
        #[arg(required = true)]
        parts: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Exit 0 even when cases are missing or failed (the summary is
        /// still printed).
        #[arg(long)]
        allow_partial: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate { scenario, out } => cmd::simulate::run(&scenario, &out),
        Command::Render {
            scenario,
            out,
            images,
            rig_pose,
            reference_frames,
        } => cmd::render::run(&scenario, &out, (images, reference_frames), rig_pose.into()),
        Command::Measure {
            image,
            rig,
            out,
            no_refine,
            straight,
            all,
            backgrounds,
        } => cmd::measure::run(&image, &rig, &out, &backgrounds, (no_refine, straight, all)),
        Command::Spread {
            inputs,
            rig,
            spread,
            out,
            backgrounds,
            bootstrap,
        } => cmd::spread::run(&inputs, &rig, &spread, &out, &backgrounds, bootstrap),
        Command::Validate {
            scenario,
            out,
            images,
            first_image,
            reference_frames,
            bootstrap,
            rig,
            rig_pose,
            joint_fit,
            twins,
        } => cmd::validate::run(
            &scenario,
            &out,
            (first_image, images, reference_frames, bootstrap),
            rig.as_deref(),
            rig_pose.into(),
            (joint_fit, twins),
        ),
        Command::Check { out, json } => cmd::check::run(out.as_deref(), json),
        Command::Sweep {
            sweep,
            out,
            shard,
            allow_partial,
        } => cmd::sweep::run(&sweep, &out, shard.as_deref(), allow_partial),
        Command::Budget {
            scenario,
            out,
            uncertainties,
            images,
            allow_partial,
        } => cmd::budget::run(
            &scenario,
            &out,
            uncertainties.as_deref(),
            images,
            allow_partial,
        ),
        Command::Trays {
            scenario,
            out,
            granules,
            mass_kg,
            seed,
        } => cmd::trays::run(&cmd::trays::Args {
            scenario: &scenario,
            out: &out,
            granules,
            mass_kg,
            seed,
        }),
        Command::Pose {
            points,
            rig,
            out,
            report,
        } => cmd::pose::run(&points, &rig, &out, report.as_deref()),
        Command::Rig { opencv, disc, out } => cmd::rig::run(&opencv, &disc, &out),
        Command::Merge {
            parts,
            out,
            allow_partial,
        } => cmd::sweep::merge(&parts, &out, allow_partial),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", error_chain(&e));
            // 2 is clap's, for a command line it refuses.
            ExitCode::from(1)
        }
    }
}

/// The error and its causes, joined by ": ". The workspace's error types
/// print their source inside their own message (so a message stands alone
/// in a case record or a log) and also expose it as `source()`: a cause
/// whose text ends the message before it is therefore already printed, and
/// is skipped rather than repeated.
fn error_chain(e: &anyhow::Error) -> String {
    let mut out = String::new();
    let mut prev = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if !prev.is_empty() && prev.ends_with(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
        prev = text;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::error_chain;

    /// An error that prints its source within its own message.
    #[derive(Debug)]
    struct Wrapping(std::io::Error);

    impl std::fmt::Display for Wrapping {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "rig.toml: {}", self.0)
        }
    }

    impl std::error::Error for Wrapping {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.0)
        }
    }

    #[test]
    fn a_source_already_in_the_message_is_not_repeated() {
        let io = std::io::Error::other("gone");
        let e = anyhow::Error::new(Wrapping(io)).context("reading the rig file");
        assert_eq!(error_chain(&e), "reading the rig file: rig.toml: gone");
    }

    #[test]
    fn a_source_not_in_the_message_is_printed() {
        let e = anyhow::Error::new(std::io::Error::other("disk full")).context("writing out");
        assert_eq!(error_chain(&e), "writing out: disk full");
    }
}
