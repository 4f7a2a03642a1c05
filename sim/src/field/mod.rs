//! The field (docs/model.md §14): the scenario's granules flown from their
//! outlet state to the ground, for `truth.json`'s landings and for the
//! simulated tray test.
//!
//! - [`Ground`]: the flight to the ground of one granule, from its
//!   world-frame outlet state, with the sim's own drag (its diameter, the
//!   material's density and drag coefficient, the air density) and the
//!   `[flight]` wind turned into the tractor frame; the layout is
//!   `model::field::Field` ([`Field::land`]), never re-derived here.
//! - [`outlet_states`]: the true outlet states of N granules of a steady
//!   feed (the sim's feed, pickup and vane slide; no flight), for a
//!   prediction "from the true outlet states".
//! - [`throw`]: those granules flown to the ground from each disc of the
//!   field (the twin mirrored), in parallel and in drop order: the
//!   [`Landed`] records a tray row collects (the binning is the measurement
//!   side's, `spread::trays`).
//!
//! Determinism: granule k draws from ChaCha8 stream k under
//! `derive_seed(seed, TRAYS_SALT)` and the results are collected in drop
//! order, so a throw does not depend on the thread count.

use std::sync::atomic::AtomicU64;

use model::field::{Disc, Field};
use model::flight::{FlightParams, Landing};
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use crate::error::Error;
pub use crate::physics::{OutletState, Outlets};
use crate::scenario::{Material, Scenario};

/// RK4 step of the flight to the ground, s: twenty times the in-frame
/// step. A ground flight lasts about a second, and a million of them are
/// the cost of a tray test; against a step ten times finer the landing
/// moves by 0.24 mm at most (`ground_step_is_converged` holds it under
/// 1 mm, on the paper's granules in a cross wind and on fast, small
/// granules thrown upward), a two-thousandth of a tray.
pub const GROUND_STEP_S: f64 = 0.02;

/// Salt of the tray test's seed: its granules are not the exposure's.
pub const TRAYS_SALT: u64 = 0x7EA5;

/// Most vane integration steps of one throw (about 50 per granule on the
/// shipped scenarios: 10⁶ granules take 5 × 10⁷).
pub const MAX_THROW_STEPS: u64 = 2_000_000_000;

/// Granules per parallel chunk: bounds the outlet states held at once and
/// paces the progress callback.
const CHUNK: usize = 1 << 15;

/// The flight of a scenario's granules to the ground of a field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ground {
    field: Field,
    material: Material,
    air_density: f64,
    g: f64,
    /// `[flight] wind_m_s` (world frame) in the tractor frame.
    wind_tractor: Vector3<f64>,
}

impl Ground {
    /// The ground flight of scenario `s`'s granules on `field`.
    pub fn new(s: &Scenario, field: Field) -> Ground {
        Ground {
            field,
            material: s.granules.resolve(),
            air_density: s.flight.air_density_kg_per_m3,
            g: s.flight.gravity_m_s2,
            wind_tractor: field.vector_to_tractor(&Vector3::from(s.flight.wind_m_s)),
        }
    }

    /// The field flown over.
    pub fn field(&self) -> &Field {
        &self.field
    }

    /// The flight constants of a granule of diameter `diameter_m`, with
    /// the RK4 step `step_s`: the sim's own drag constant (docs/model.md §5).
    pub fn params(&self, diameter_m: f64, step_s: f64) -> FlightParams {
        FlightParams {
            drag_k_per_m: FlightParams::drag_k(
                self.air_density,
                self.material.drag_coefficient,
                self.material.density_kg_per_m3,
                diameter_m,
            ),
            g_m_s2: self.g,
            wind_m_s: self.wind_tractor,
            step_s,
        }
    }

    /// Where a granule of diameter `diameter_m` leaving `disc` at world
    /// point `point_m` with world velocity `velocity_m_s` lands (tractor
    /// frame; `t_s` from the outlet); `None` if still in the air after
    /// `model::field::MAX_FLIGHT_TIME_S`.
    pub fn land(
        &self,
        disc: Disc,
        point_m: &Point3<f64>,
        velocity_m_s: &Vector3<f64>,
        diameter_m: f64,
    ) -> Option<Landing> {
        self.land_with_step(disc, point_m, velocity_m_s, diameter_m, GROUND_STEP_S)
    }

    /// [`Ground::land`] with another RK4 step (for the convergence test).
    pub fn land_with_step(
        &self,
        disc: Disc,
        point_m: &Point3<f64>,
        velocity_m_s: &Vector3<f64>,
        diameter_m: f64,
        step_s: f64,
    ) -> Option<Landing> {
        let params = self.params(diameter_m, step_s);
        self.field.land(disc, point_m, velocity_m_s, &params)
    }
}

/// The true outlet states of `count` granules of the scenario's steady
/// feed under `seed` (the tray test's granules: `throw` with the same
/// scenario, count and seed flies exactly these). Drops that stay on the
/// disc are counted in `stuck` and have no state.
pub fn outlet_states(s: &Scenario, count: usize, seed: u64) -> Result<Outlets, Error> {
    let steps = AtomicU64::new(0);
    let mut out = Outlets {
        states: Vec::with_capacity(count),
        stuck: 0,
    };
    for start in (0..count).step_by(CHUNK) {
        let part = chunk(s, seed, start, count, &steps)?;
        out.states.extend(part.states);
        out.stuck += part.stuck;
    }
    Ok(out)
}

fn chunk(
    s: &Scenario,
    seed: u64,
    start: usize,
    count: usize,
    steps: &AtomicU64,
) -> Result<Outlets, Error> {
    let drops = start..(start + CHUNK).min(count);
    let chacha = model::seed::derive_seed(seed, TRAYS_SALT);
    crate::physics::outlet_states(s, chacha, drops, steps, MAX_THROW_STEPS)
}

/// One granule on the ground, from one disc.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Landed {
    /// Its drop number ([`OutletState::index`]).
    pub index: usize,
    /// The disc that threw it.
    pub disc: Disc,
    /// Landing point `[x_along, y_across]`, tractor frame, m; `None` if it
    /// was still in the air after `model::field::MAX_FLIGHT_TIME_S`.
    pub landing_m: Option<[f64; 2]>,
    /// Flight time from the outlet to the ground, s.
    pub flight_time_s: Option<f64>,
    /// Its mass, kg.
    pub mass_kg: f64,
    /// Its diameter, m.
    pub diameter_m: f64,
}

/// A tray test's granules on the ground.
#[derive(Debug, Clone, PartialEq)]
pub struct Throw {
    /// The field they were thrown on.
    pub field: Field,
    /// Drops fed to each disc (stuck ones included).
    pub drops: usize,
    /// Drops per disc that never left it.
    pub stuck: usize,
    /// Every granule that left a disc: in drop order, and for each drop
    /// the measured disc, then the twin.
    pub landed: Vec<Landed>,
}

/// Feeds `count` granules to each disc of `field` (the same outlet states,
/// the twin's mirrored: docs/model.md §14) and flies them to the ground.
/// `progress(done)` is called with the granules done so far, in order.
pub fn throw(
    s: &Scenario,
    field: &Field,
    count: usize,
    seed: u64,
    progress: &dyn Fn(usize),
) -> Result<Throw, Error> {
    s.validate()?;
    field.validate("field")?;
    crate::scenario::field::check_granules("granules", count)?;
    let ground = Ground::new(s, *field);
    let steps = AtomicU64::new(0);
    let mut out = Throw {
        field: *field,
        drops: count,
        stuck: 0,
        landed: Vec::with_capacity(count * field.disc_list().len()),
    };
    for start in (0..count).step_by(CHUNK) {
        let part = chunk(s, seed, start, count, &steps)?;
        out.stuck += part.stuck;
        let landed: Vec<Landed> = part
            .states
            .par_iter()
            .flat_map_iter(|o| {
                field
                    .disc_list()
                    .iter()
                    .map(move |&disc| land_one(&ground, disc, o))
            })
            .collect();
        out.landed.extend(landed);
        progress((start + CHUNK).min(count));
    }
    Ok(out)
}

fn land_one(ground: &Ground, disc: Disc, o: &OutletState) -> Landed {
    let l = ground.land(disc, &o.point_m, &o.velocity_m_s, o.diameter_m);
    Landed {
        index: o.index,
        disc,
        landing_m: l.map(|l| [l.point.x, l.point.y]),
        flight_time_s: l.map(|l| l.t_s),
        mass_kg: o.mass_kg,
        diameter_m: o.diameter_m,
    }
}

#[cfg(test)]
mod tests;
