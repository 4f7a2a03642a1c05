//! The error budget of a rig before it is built: which rig quantity a user
//! can get wrong costs how much accuracy, how precisely each must be known,
//! and what the user's own uncertainties add up to.
//!
//! A budget renders a scenario's exposures once with the truth, then
//! measures them with the true rig (the baseline) and with rigs that have
//! one quantity off by a set step, on each side; and, given the user's
//! standard deviations, with rigs that have every quantity off at once by
//! a random draw (the Monte Carlo). The parts, in the order a budget uses
//! them:
//! - [`spec`]: the [`spec::Quantity`]s, their steps, the targets and the
//!   user's uncertainties ([`spec::BudgetSpec`], the budget file);
//! - [`perturb`]: the rig with some quantities off
//!   ([`perturb::perturbed`]; an attitude error gives the rig a pose);
//! - [`run`]: the cases ([`run::budget_cases`]) run in parallel into the
//!   sweep's journal of case records, resumably ([`run::run_budget`]);
//! - [`table`]: sensitivities, tolerances, the combined error
//!   ([`table::budget_result`]) and `budget.csv` / `budget.md`;
//! - [`plot`]: `budget.svg`, the tornado chart.

pub mod perturb;
pub mod plot;
pub mod run;
pub mod spec;
pub mod table;

pub use run::{BudgetCase, BudgetInputs, budget_cases, run_budget};
pub use spec::{BudgetSpec, Quantity};
pub use table::{BudgetResult, budget_result};

use crate::error::Error;

/// The output files of a budget: `budget.csv`, `budget.md`, `budget.svg`,
/// `budget.json`, and the perturbed rigs of the ± cases (`rigs/NAME.toml`),
/// so any case can be re-run with `spreadcam validate --rig`.
pub fn budget_files(
    result: &BudgetResult,
    inputs: &BudgetInputs,
    cases: &[BudgetCase],
) -> Result<Vec<(String, Vec<u8>)>, Error> {
    let json = serde_json::to_string_pretty(result).map_err(|e| Error::Report(Box::new(e)))?;
    let mut files = vec![
        (
            "budget.csv".to_string(),
            table::csv_text(result).into_bytes(),
        ),
        (
            "budget.md".to_string(),
            table::markdown(result).into_bytes(),
        ),
        (
            "budget.svg".to_string(),
            plot::tornado_svg(result)?.into_bytes(),
        ),
        ("budget.json".to_string(), json.into_bytes()),
    ];
    for c in cases.iter().filter(|c| !c.name.starts_with("mc-")) {
        if let Ok(rig) = perturb::perturbed(inputs.rig, &c.deltas) {
            files.push((
                format!("rigs/{}.toml", c.name),
                rig.to_toml_string().into_bytes(),
            ));
        }
    }
    Ok(files)
}
