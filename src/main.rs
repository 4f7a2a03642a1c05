//! `spreadcam`: simulate, render, measure and validate single-image outlet
//! velocity measurement for centrifugal spreaders.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;
#[allow(dead_code)] // wired into the commands with the hardening issue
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
        /// Run only part K of N of the grid (e.g. 2/8).
        #[arg(long)]
        shard: Option<String>,
    },
    /// Join the sweep.csv files of several shards.
    Merge {
        /// Shard output directories.
        #[arg(required = true)]
        parts: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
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
        } => cmd::render::run(&scenario, &out, images),
        Command::Measure {
            image,
            rig,
            out,
            no_refine,
        } => cmd::measure::run(&image, &rig, &out, no_refine),
        Command::Validate {
            scenario,
            out,
            images,
        } => cmd::validate::run(&scenario, &out, images),
        Command::Check { out, json } => cmd::check::run(out.as_deref(), json),
        Command::Sweep { sweep, out, shard } => cmd::sweep::run(&sweep, &out, shard.as_deref()),
        Command::Merge { parts, out } => cmd::sweep::merge(&parts, &out),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
