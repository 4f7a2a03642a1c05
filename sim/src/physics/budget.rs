//! The running totals behind a simulation's caps
//! (`crate::scenario::budget`), shared by the parallel drops.
//!
//! Each drop checks the steps spent before it runs and adds its own, and a
//! granule is kept only while the kept granules and their bytes stay within
//! their caps. A spent budget makes the simulation an error, so the totals
//! never change what a simulation within them returns.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};

use super::feed::{Drop, Setup, simulate_drop};
use super::granule::Granule;
use crate::error::Error;
use crate::scenario::{Scenario, budget};

/// What one drop contributes to a simulation.
pub(super) enum Outcome {
    Stuck,
    Irrelevant,
    Kept(Box<Granule>),
    /// Not simulated or not kept: the simulation's budget is spent.
    OverBudget,
}

pub(super) struct Budget {
    steps: AtomicU64,
    kept: AtomicUsize,
    kept_bytes: AtomicUsize,
    spent: AtomicBool,
}

impl Budget {
    pub(super) fn new() -> Self {
        Budget {
            steps: AtomicU64::new(0),
            kept: AtomicUsize::new(0),
            kept_bytes: AtomicUsize::new(0),
            spent: AtomicBool::new(false),
        }
    }

    /// Whether a drop may still be simulated.
    fn may_run(&self) -> bool {
        if self.steps.load(Ordering::Relaxed) > budget::MAX_STEPS {
            self.spent.store(true, Ordering::Relaxed);
        }
        !self.spent.load(Ordering::Relaxed)
    }

    /// Counts a drop's steps and, if given, its kept granule; false once a
    /// cap is passed.
    fn charge(&self, steps: usize, keep: Option<&Granule>) -> bool {
        self.steps.fetch_add(steps as u64, Ordering::Relaxed);
        if let Some(g) = keep {
            let kept = self.kept.fetch_add(1, Ordering::Relaxed) + 1;
            let bytes = self.kept_bytes.fetch_add(g.bytes(), Ordering::Relaxed) + g.bytes();
            if kept > budget::MAX_KEPT || bytes > budget::MAX_KEPT_BYTES {
                self.spent.store(true, Ordering::Relaxed);
            }
        }
        !self.spent.load(Ordering::Relaxed)
    }

    /// The error of a spent budget, naming the fields that size the work.
    pub(super) fn error(&self, s: &Scenario) -> Error {
        Error::invalid(
            "feed.mass_flow_kg_per_s",
            s.feed.mass_flow_kg_per_s,
            format!(
                "a simulation within {} kept granules, {} bytes of paths and {} integration steps \
                 (sized by feed.mass_flow_kg_per_s, exposure.duration_ms = {}, flight.max_time_s = {}, \
                 flight.step_ms = {}, disc.step_deg = {}; it reached {} granules, {} bytes, {} steps)",
                budget::MAX_KEPT,
                budget::MAX_KEPT_BYTES,
                budget::MAX_STEPS,
                s.exposure.duration_ms,
                s.flight.max_time_s,
                s.flight.step_ms,
                s.disc.step_deg,
                self.kept.load(Ordering::Relaxed),
                self.kept_bytes.load(Ordering::Relaxed),
                self.steps.load(Ordering::Relaxed),
            ),
        )
    }

    /// Drop `k` (as `simulate_drop`) under the budget; a thrown granule is
    /// kept if `keep` says so.
    pub(super) fn drop(
        &self,
        setup: &Setup,
        k: i64,
        index: usize,
        slot: (f64, f64),
        keep: impl Fn(&Granule) -> bool,
    ) -> Outcome {
        if !self.may_run() {
            return Outcome::OverBudget;
        }
        let (drop, steps) = simulate_drop(setup, k, index, slot.0, slot.1);
        match drop {
            Drop::Stuck => {
                self.charge(steps, None);
                Outcome::Stuck
            }
            Drop::Thrown(g) if keep(&g) => {
                if self.charge(steps, Some(&g)) {
                    Outcome::Kept(g)
                } else {
                    Outcome::OverBudget
                }
            }
            Drop::Thrown(_) => {
                self.charge(steps, None);
                Outcome::Irrelevant
            }
        }
    }
}
