//! Granule physics: feed, pickup, sliding along a vane, outlet, flight.
//!
//! [`simulate`] drops granules onto the disc at the scenario's mass flow and
//! returns, as a [`Simulation`], every [`Granule`] that is on a vane or in
//! flight at some time in a [`TimeWindow`] (the exposure).
//! [`simulate_count`] does the same with an exact number of drops (for
//! benchmarks and dense renders). Each granule carries its ground truth
//! ([`GranuleTruth`]: vane, outlet time, θ_vane, θ_out, Ω_out, velocity
//! components, ejection point, diameter) and its whole path, with
//! [`Granule::position_at`] / [`Granule::velocity_at`] for the renderer.
//! [`vane_angle_rad`] gives the disc's pose for drawing the turning vanes.
//! [`outlet_states`] stops at the tip: the [`OutletState`]s of a steady
//! feed (world-frame ejection point and velocity, diameter, mass), which
//! `crate::field` flies to the ground.
//!
//! The sequence per granule (docs/model.md §2–5):
//! 1. drop k falls at a time uniform in its slot `[kΔ, (k+1)Δ)` (Δ = mean
//!    granule mass / mass flow), at a world polar angle ψ uniform in the feed
//!    sector and a radius r_f uniform in the feed's range;
//! 2. it is picked up, at rest relative to the disc, by the first vane whose
//!    line sweeps through ψ at radius r_f after the drop;
//! 3. it slides to the tip ([`vane::slide`]), RK4 in the disc frame, and the
//!    last step is cut to end exactly at the tip;
//! 4. the outlet velocity is formed by `model::kinematics` from the
//!    relative speed u at the tip, and the granule flies
//!    ([`model::flight::fly_until_crossing`]) until its horizontal radius reaches
//!    `flight.max_radius_m` or `flight.max_time_s` has passed.
//!
//! Every granule's random draws come from its own ChaCha8 stream (the
//! scenario seed, stream = drop number), so results do not depend on the
//! thread count; granules are simulated in parallel with rayon and
//! collected in drop order.
//!
//! The model disc turns counter-clockwise; a clockwise disc is simulated
//! as the mirror image (world y → −y) of a ccw one: the feed angles and vane
//! offsets are mirrored in, positions and velocities mirrored out, all
//! through `model::frame::Sense`.
//!
//! The parts: `feed` (one drop's draws, pickup, slide and flight), `pose`
//! (a vane's disc-frame state in the world), `granule` ([`Granule`] and its
//! path) and [`vane`] (the slide itself).

mod budget;
mod feed;
mod granule;
mod pose;
pub mod vane;

use std::f64::consts::TAU;
use std::sync::atomic::{AtomicU64, Ordering};

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::scenario::{Scenario, budget::MAX_DROPS};
use budget::{Budget, Outcome};
use feed::Setup;
pub use granule::Granule;
use vane::{VaneParams, slide};

/// A closed time interval `[start_s, end_s]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TimeWindow {
    pub start_s: f64,
    pub end_s: f64,
}

impl TimeWindow {
    /// The scenario's exposure window.
    pub fn exposure(s: &Scenario) -> Self {
        TimeWindow {
            start_s: s.exposure.start(),
            end_s: s.exposure.end(),
        }
    }

    fn check(&self) -> Result<(), Error> {
        if !(self.start_s.is_finite() && self.end_s.is_finite() && self.end_s >= self.start_s) {
            return Err(Error::invalid(
                "window",
                format!("[{}, {}]", self.start_s, self.end_s),
                "finite with end_s ≥ start_s",
            ));
        }
        Ok(())
    }
}

/// The ground truth of one granule, as written to `truth.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GranuleTruth {
    /// Index of the vane that threw it.
    pub vane: usize,
    /// Time it left the tip, s.
    pub t_out_s: f64,
    /// World polar angle of the ejection point, degrees in [0, 360).
    pub theta_vane_deg: f64,
    /// Horizontal outlet angle from the tangent, degrees.
    pub theta_out_deg: f64,
    /// Vertical outlet angle, degrees.
    pub omega_out_deg: f64,
    /// Radial, tangential (in the rotation direction) and vertical outlet
    /// velocity components, m/s.
    pub v_r: f64,
    pub v_t: f64,
    pub v_k: f64,
    /// Outlet speed, m/s.
    pub speed: f64,
    /// Ejection point E in the world frame, m.
    pub ejection_point_m: [f64; 3],
    /// Granule diameter, m.
    pub diameter_m: f64,
}

/// The granules of a scenario relevant to a window, with diagnostics.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    /// In drop order.
    pub granules: Vec<Granule>,
    /// Drops that never left the disc (excluded from `granules`).
    pub stuck: usize,
    /// Drops simulated in all (stuck, irrelevant to the window, or kept).
    pub drops: usize,
    /// The window asked for.
    pub window: TimeWindow,
}

impl Simulation {
    /// Mean outlet speed of the kept granules, m/s (NaN if none).
    pub fn mean_speed(&self) -> f64 {
        self.granules.iter().map(|g| g.truth.speed).sum::<f64>() / self.granules.len() as f64
    }
}

/// World polar angle of vane `vane`'s horizontal direction h at `t_s`,
/// radians in [0, 2π) (mirrored for a cw disc).
pub fn vane_angle_rad(s: &Scenario, vane: usize, t_s: f64) -> f64 {
    let offsets = s.vane_offsets_rad();
    let phi = offsets.get(vane).copied().unwrap_or(0.0);
    wrap(phi + s.disc.sense.mirror_angle(s.omega_rad_s() * t_s), TAU)
}

/// `x` wrapped into `[0, period)`. `rem_euclid` alone can return `period`
/// itself for a tiny negative `x` (rounding), which the half-open range
/// promised to callers excludes.
fn wrap(x: f64, period: f64) -> f64 {
    let r = x.rem_euclid(period);
    if r >= period { 0.0 } else { r }
}

/// Simulates the scenario's feed and returns every granule on a vane or in
/// flight at some time in `window`, in drop order.
///
/// Drops are simulated backwards in time from the window's end, in blocks of
/// at least one revolution's worth, until three consecutive blocks hold no
/// granule that reaches the window (the feed is steady, so earlier granules
/// have long left the followed radius).
pub fn simulate(s: &Scenario, window: TimeWindow) -> Result<Simulation, Error> {
    s.validate()?;
    window.check()?;
    let setup = Setup::new(s);
    let slot = setup.mean_mass() / s.feed.mass_flow_kg_per_s;
    let too_much = |what: &str| {
        Error::invalid(
            "feed.mass_flow_kg_per_s",
            s.feed.mass_flow_kg_per_s,
            format!("a flow needing at most {what} for this window"),
        )
    };
    let per_rev = (TAU / setup.omega / slot).ceil();
    if per_rev > (MAX_DROPS / 4) as f64 {
        return Err(too_much(&format!(
            "{} granule drops per revolution",
            MAX_DROPS / 4
        )));
    }
    let budget = Budget::new();
    let block = (per_rev as i64).max(256);
    let k_hi = (window.end_s / slot).floor() as i64;
    let mut kept: Vec<Vec<Granule>> = Vec::new();
    let (mut stuck, mut drops) = (0, 0usize);
    let mut empty_blocks = 0;
    let mut top = k_hi;
    while empty_blocks < 3 {
        drops += block as usize;
        if drops > MAX_DROPS {
            return Err(too_much(&format!("{MAX_DROPS} granule drops")));
        }
        // Irrelevant granules are dropped inside the parallel map, so a
        // block never holds more paths than the window needs.
        let results: Vec<Outcome> = ((top - block + 1)..=top)
            .into_par_iter()
            .map(|k| {
                let slot_k = (k as f64 * slot, slot);
                budget.drop(&setup, k, (k_hi - k) as usize, slot_k, |g| {
                    g.overlaps(&window)
                })
            })
            .collect();
        let mut this = Vec::new();
        for r in results {
            match r {
                Outcome::Stuck => stuck += 1,
                Outcome::Kept(g) => this.push(*g),
                Outcome::Irrelevant => {}
                Outcome::OverBudget => return Err(budget.error(s)),
            }
        }
        empty_blocks = if this.is_empty() { empty_blocks + 1 } else { 0 };
        kept.push(this);
        top -= block;
    }
    // Blocks were produced newest first; drop order is oldest first.
    let mut granules: Vec<Granule> = kept.into_iter().rev().flatten().collect();
    land_kept(&setup, &mut granules);
    let first = granules.first().map(|g| g.index).unwrap_or(0);
    for g in &mut granules {
        // Renumber so indices run from 0 in drop order: the stream stays
        // tied to the absolute slot, the index is for people.
        g.index = first - g.index;
    }
    Ok(Simulation {
        granules,
        stuck,
        drops,
        window,
    })
}

/// Simulates exactly `count` drops, spread evenly over the drop times whose
/// granules can reach `window` (estimated from the scenario's nominal
/// granule), and returns every granule thrown (stuck ones are counted, not
/// returned; granules outside the window are kept, so the count is exact).
pub fn simulate_count(s: &Scenario, window: TimeWindow, count: usize) -> Result<Simulation, Error> {
    s.validate()?;
    window.check()?;
    let setup = Setup::new(s);
    // Nominal granule: mean properties, mid feed radius, to size the span of
    // drop times that matter.
    let m = &setup.material;
    let r_f = 0.5 * (setup.feed_r.0 + setup.feed_r.1);
    let ell_f = (r_f * r_f - setup.offset * setup.offset).max(0.0).sqrt();
    let params = VaneParams {
        omega: setup.omega,
        cone: setup.cone,
        offset: setup.offset,
        mu_vane: m.friction_vane,
        mu_disc: m.friction_disc,
        g: setup.g,
        s_tip: setup.s_tip,
        step_s: setup.step_vane_s,
    };
    let on_vane = slide(&params, ell_f / setup.cone.cos())
        .map(|p| p.duration_s())
        .unwrap_or(0.0);
    // Flight to the followed radius at the tip speed, ignoring drag: a
    // lower bound of the flight time, which keeps most drops visible.
    let tip_speed = setup.omega * s.disc.vane_radius_m;
    let in_flight = (setup.max_radius - s.disc.vane_radius_m) / tip_speed;
    let wait = TAU / setup.omega / setup.phases.len() as f64;
    let span = (window.end_s - window.start_s) + on_vane + in_flight + 0.5 * wait;
    let slot = span / count.max(1) as f64;
    let t0 = window.end_s - span;
    let budget = Budget::new();
    let results: Vec<Outcome> = (0..count)
        .into_par_iter()
        .map(|i| budget.drop(&setup, i as i64, i, (t0 + i as f64 * slot, slot), |_| true))
        .collect();
    let mut granules = Vec::with_capacity(count);
    let mut stuck = 0;
    for r in results {
        match r {
            Outcome::Stuck => stuck += 1,
            Outcome::Kept(g) => granules.push(*g),
            Outcome::Irrelevant => {}
            Outcome::OverBudget => return Err(budget.error(s)),
        }
    }
    land_kept(&setup, &mut granules);
    Ok(Simulation {
        granules,
        stuck,
        drops: count,
        window,
    })
}

/// With a `[field]`, flies the kept granules (the measured disc's) to the
/// ground for the truth: only those kept, so a window's irrelevant drops
/// cost no ground flight.
fn land_kept(setup: &Setup, granules: &mut [Granule]) {
    let Some(ground) = &setup.ground else {
        return;
    };
    granules.par_iter_mut().for_each(|g| {
        let e = Point3::from(Vector3::from(g.truth.ejection_point_m));
        g.landing = ground.land(
            model::field::Disc::Measured,
            &e,
            &g.velocity_out,
            g.diameter_m,
        );
    });
}

/// A granule as it leaves its vane tip, in the world frame of
/// docs/model.md §1 (for a cw disc already mirrored out): what a flight to
/// the ground starts from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutletState {
    /// Drop number (its random stream).
    pub index: usize,
    /// Index of the vane that threw it.
    pub vane: usize,
    /// Time it left the tip, s.
    pub t_out_s: f64,
    /// Ejection point E, world frame, m (in the ejection plane: z = 0).
    pub point_m: Point3<f64>,
    /// Outlet velocity, world frame, m/s.
    pub velocity_m_s: Vector3<f64>,
    /// Diameter, m.
    pub diameter_m: f64,
    /// Mass (a sphere of the material's density), kg.
    pub mass_kg: f64,
}

/// The outlet states of some drops of a steady feed.
#[derive(Debug, Clone, PartialEq)]
pub struct Outlets {
    /// The drops that left the disc, in drop order.
    pub states: Vec<OutletState>,
    /// Drops that never left it.
    pub stuck: usize,
}

/// The outlet states of drops `drops` of the scenario's steady feed (drop k
/// falls in its slot `[kΔ, (k+1)Δ)`, Δ = mean granule mass / mass flow),
/// each from its own ChaCha8 stream k under `seed` (in place of the
/// scenario's): the draws, pickup and slide of [`simulate`], without the
/// flight. `steps` counts the vane integration steps across calls; once it
/// passes `max_steps` the remaining drops are not simulated and the call is
/// an error naming the fields that size the work.
pub fn outlet_states(
    s: &Scenario,
    seed: u64,
    drops: std::ops::Range<usize>,
    steps: &AtomicU64,
    max_steps: u64,
) -> Result<Outlets, Error> {
    let mut setup = Setup::new(s);
    setup.seed = seed;
    let slot = setup.mean_mass() / s.feed.mass_flow_kg_per_s;
    let material = setup.material;
    let results: Vec<Result<Option<OutletState>, ()>> = drops
        .into_par_iter()
        .map(|k| {
            if steps.load(Ordering::Relaxed) > max_steps {
                return Err(());
            }
            let (tip, n) = feed::to_tip(&setup, k as i64, k as f64 * slot, slot);
            steps.fetch_add(n as u64, Ordering::Relaxed);
            Ok(tip.map(|t| OutletState {
                index: k,
                vane: t.vane,
                t_out_s: t.t_out,
                point_m: t.pose.world_point(t.e_model),
                velocity_m_s: t.pose.world_vector(t.v0),
                diameter_m: t.diameter,
                mass_kg: material.granule_mass_kg(t.diameter),
            }))
        })
        .collect();
    let mut out = Outlets {
        states: Vec::with_capacity(results.len()),
        stuck: 0,
    };
    for r in results {
        match r {
            Ok(Some(state)) => out.states.push(state),
            Ok(None) => out.stuck += 1,
            Err(()) => {
                return Err(Error::invalid(
                    "disc.step_deg",
                    s.disc.step_deg,
                    format!(
                        "a throw within {max_steps} vane integration steps (sized by \
                         trays.granules and disc.step_deg; granules that take long to leave \
                         the vane cost the most)"
                    ),
                ));
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests;
