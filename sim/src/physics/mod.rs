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
//!
//! The sequence per granule (MODEL.md §2–5):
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
//! offsets are mirrored in, positions and velocities mirrored out.

pub mod vane;

use std::f64::consts::TAU;

use model::kinematics::outlet_from_relative_speed;
use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::scenario::{Material, Scenario};
use model::flight::{FlightParams, FlightPath, fly_until_crossing};
use model::frame::Sense;
use vane::{VaneParams, VanePath, slide};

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

/// The disc quantities a granule's path needs to turn disc-frame states
/// into world positions.
#[derive(Debug, Clone, Copy, PartialEq)]
struct DiscPose {
    omega: f64,
    offset: f64,
    cone: f64,
    s_tip: f64,
    /// Model-frame (ccw) angle of the vane's h at t = 0.
    phase: f64,
    /// −1 for a cw disc (mirror y), +1 for ccw.
    mirror: f64,
}

impl DiscPose {
    /// Model-frame world position and velocity of a point at `(s, ṡ)` on the
    /// vane at time `t`.
    fn state(&self, t: f64, s: f64, sdot: f64) -> (Point3<f64>, Vector3<f64>) {
        let beta = self.phase + self.omega * t;
        let (sb, cb) = beta.sin_cos();
        let h = Vector3::new(cb, sb, 0.0);
        let tdir = Vector3::new(-sb, cb, 0.0);
        let (so, co) = self.cone.sin_cos();
        let ell = s * co;
        let p = Point3::from(
            self.offset * tdir + ell * h + Vector3::new(0.0, 0.0, (s - self.s_tip) * so),
        );
        let e = co * h + Vector3::new(0.0, 0.0, so);
        let v = self.omega * Vector3::new(-p.y, p.x, 0.0) + sdot * e;
        (p, v)
    }

    fn mirror_p(&self, p: Point3<f64>) -> Point3<f64> {
        Point3::new(p.x, self.mirror * p.y, p.z)
    }

    fn mirror_v(&self, v: Vector3<f64>) -> Vector3<f64> {
        Vector3::new(v.x, self.mirror * v.y, v.z)
    }
}

/// One simulated granule with its truth and path.
#[derive(Debug, Clone, PartialEq)]
pub struct Granule {
    /// Drop ordinal: in [`simulate`], counted from the oldest drop kept
    /// (so increasing in drop order, with gaps where drops were irrelevant
    /// or stuck); in [`simulate_count`], the drop number 0..count.
    pub index: usize,
    /// Index of the vane that threw it.
    pub vane: usize,
    pub diameter_m: f64,
    pub reflectance: f64,
    /// Time it fell onto the disc, s.
    pub t_drop_s: f64,
    /// Time a vane picked it up, s.
    pub t_pickup_s: f64,
    /// Time it left the tip, s.
    pub t_out_s: f64,
    /// Per-granule friction coefficients (vane, disc).
    pub friction_vane: f64,
    pub friction_disc: f64,
    pub truth: GranuleTruth,
    pose: DiscPose,
    vane_path: VanePath,
    /// World frame (already mirrored for a cw disc).
    flight: FlightPath,
}

impl Granule {
    /// World position at `t_s`; `None` outside `[t_pickup_s, t_end_s]`.
    pub fn position_at(&self, t_s: f64) -> Option<Point3<f64>> {
        if t_s < self.t_out_s {
            let (s, sdot) = self.vane_path.state_at(t_s - self.t_pickup_s)?;
            let (p, _) = self.pose.state(t_s, s, sdot);
            Some(self.pose.mirror_p(p))
        } else {
            self.flight.position_at(t_s)
        }
    }

    /// World velocity at `t_s`; `None` outside `[t_pickup_s, t_end_s]`.
    pub fn velocity_at(&self, t_s: f64) -> Option<Vector3<f64>> {
        if t_s < self.t_out_s {
            let (s, sdot) = self.vane_path.state_at(t_s - self.t_pickup_s)?;
            let (_, v) = self.pose.state(t_s, s, sdot);
            Some(self.pose.mirror_v(v))
        } else {
            self.flight.velocity_at(t_s)
        }
    }

    /// End of the followed flight, s.
    pub fn t_end_s(&self) -> f64 {
        self.flight.t_end_s()
    }

    /// The flight part of the path (world frame).
    pub fn flight(&self) -> &FlightPath {
        &self.flight
    }

    /// The slide along the vane (disc frame, times from pickup).
    pub fn vane_path(&self) -> &VanePath {
        &self.vane_path
    }

    /// Whether the granule is on a vane or in flight at some time in `w`.
    pub fn overlaps(&self, w: &TimeWindow) -> bool {
        self.t_pickup_s <= w.end_s && self.t_end_s() >= w.start_s
    }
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
    wrap(phi + s.disc.sense.sign() * s.omega_rad_s() * t_s, TAU)
}

/// `x` wrapped into `[0, period)`. `rem_euclid` alone can return `period`
/// itself for a tiny negative `x` (rounding), which the half-open range
/// promised to callers excludes.
fn wrap(x: f64, period: f64) -> f64 {
    let r = x.rem_euclid(period);
    if r >= period { 0.0 } else { r }
}

/// Everything per-scenario the per-granule work shares.
struct Setup {
    omega: f64,
    sign: f64,
    sense: Sense,
    offset: f64,
    cone: f64,
    s_tip: f64,
    step_vane_s: f64,
    /// Model-frame vane phases.
    phases: Vec<f64>,
    material: Material,
    feed_r: (f64, f64),
    /// World-frame feed sector start and width, radians.
    sector: (f64, f64),
    g: f64,
    air_density: f64,
    wind_model: Vector3<f64>,
    flight_step_s: f64,
    max_radius: f64,
    max_time: f64,
    seed: u64,
    geom: model::kinematics::VaneGeometry,
}

impl Setup {
    fn new(s: &Scenario) -> Self {
        let omega = s.omega_rad_s();
        let sign = s.disc.sense.sign();
        let offset = s.vane_offset_m();
        let cone = s.disc.cone_angle_deg.to_radians();
        let r_tip = s.disc.vane_radius_m;
        let s_tip = (r_tip * r_tip - offset * offset).sqrt() / cone.cos();
        let w = s.flight.wind_m_s;
        Setup {
            omega,
            sign,
            sense: s.disc.sense,
            offset,
            cone,
            s_tip,
            step_vane_s: s.disc.step_deg.to_radians() / omega,
            phases: s.vane_offsets_rad().iter().map(|p| sign * p).collect(),
            material: s.granules.resolve(),
            feed_r: (s.feed.radius_min_m, s.feed.radius_max_m),
            sector: (
                s.feed.sector_start_deg.to_radians(),
                s.feed.sector_width_deg.to_radians(),
            ),
            g: s.flight.gravity_m_s2,
            air_density: s.flight.air_density_kg_per_m3,
            wind_model: Vector3::new(w[0], sign * w[1], w[2]),
            flight_step_s: s.flight.step_ms * 1e-3,
            max_radius: s.flight.max_radius_m,
            max_time: s.flight.max_time_s,
            seed: s.seed,
            geom: s.vane_geometry(),
        }
    }

    /// Mean granule mass, kg (E[d³] of the normal, truncation neglected).
    fn mean_mass(&self) -> f64 {
        let m = &self.material;
        let d = m.diameter_mean_mm * 1e-3;
        let sd = m.diameter_sd_mm * 1e-3;
        m.density_kg_per_m3 * std::f64::consts::PI / 6.0 * (d * d * d + 3.0 * d * sd * sd)
    }

    fn rng(&self, k: i64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(k as u64);
        rng
    }
}

/// A standard normal truncated at ±3.
fn normal3(rng: &mut ChaCha8Rng) -> f64 {
    loop {
        let z: f64 = rng.sample(StandardNormal);
        if z.abs() <= 3.0 {
            return z;
        }
    }
}

/// The outcome of one drop.
enum Drop {
    Stuck,
    Thrown(Box<Granule>),
}

/// Simulates drop `k`, falling at `slot_start + U · slot` (U from its stream).
fn simulate_drop(setup: &Setup, k: i64, index: usize, slot_start: f64, slot: f64) -> Drop {
    let mut rng = setup.rng(k);
    // Fixed draw order, so a granule's properties never depend on others.
    let u_time: f64 = rng.random();
    let u_angle: f64 = rng.random();
    let u_radius: f64 = rng.random();
    let z_d = normal3(&mut rng);
    let z_mv = normal3(&mut rng);
    let z_md = normal3(&mut rng);
    let z_refl = normal3(&mut rng);
    let m = &setup.material;
    let t_drop = slot_start + u_time * slot;
    let psi_world = setup.sector.0 + u_angle * setup.sector.1;
    let psi = setup.sign * psi_world;
    let r_f = setup.feed_r.0 + u_radius * (setup.feed_r.1 - setup.feed_r.0);
    let diameter = (m.diameter_mean_mm + m.diameter_sd_mm * z_d) * 1e-3;
    let mu_v = (m.friction_vane + m.friction_sd * z_mv).max(0.0);
    let mu_d = (m.friction_disc + m.friction_sd * z_md).max(0.0);
    let reflectance = (m.reflectance + m.reflectance_sd * z_refl).clamp(0.0, 1.0);

    // Pickup: the vane line passes world angle ψ at radius r_f when
    // β_i(t) + δ = ψ, with δ the polar angle of that point relative to h.
    let ell_f = (r_f * r_f - setup.offset * setup.offset).max(0.0).sqrt();
    let delta = setup.offset.atan2(ell_f);
    let (vane, t_pickup) = setup
        .phases
        .iter()
        .enumerate()
        .map(|(i, phi)| {
            let wait = (psi - delta - phi - setup.omega * t_drop).rem_euclid(TAU) / setup.omega;
            (i, t_drop + wait)
        })
        .fold(
            (0, f64::INFINITY),
            |best, c| if c.1 < best.1 { c } else { best },
        );

    let params = VaneParams {
        omega: setup.omega,
        cone: setup.cone,
        offset: setup.offset,
        mu_vane: mu_v,
        mu_disc: mu_d,
        g: setup.g,
        s_tip: setup.s_tip,
        step_s: setup.step_vane_s,
    };
    let s0 = ell_f / setup.cone.cos();
    let Ok(vane_path) = slide(&params, s0) else {
        return Drop::Stuck;
    };
    // The vane's phase at t = 0 such that β(t) = phase + ω t.
    let pose = DiscPose {
        omega: setup.omega,
        offset: setup.offset,
        cone: setup.cone,
        s_tip: setup.s_tip,
        phase: setup.phases[vane],
        mirror: setup.sign,
    };
    let t_out = t_pickup + vane_path.duration_s();
    let u = vane_path.outlet_speed();
    let (e_model, _) = pose.state(t_out, setup.s_tip, u);
    let outlet = outlet_from_relative_speed(&setup.geom, setup.omega, u);
    let r_hat = Vector3::new(e_model.x, e_model.y, 0.0).normalize();
    let t_hat = Vector3::new(-r_hat.y, r_hat.x, 0.0);
    let v0 = outlet.v_r * r_hat + outlet.v_t * t_hat + Vector3::new(0.0, 0.0, outlet.v_k);

    let fp = FlightParams {
        drag_k_per_m: FlightParams::drag_k(
            setup.air_density,
            m.drag_coefficient,
            m.density_kg_per_m3,
            diameter,
        ),
        g_m_s2: setup.g,
        wind_m_s: setup.wind_model,
        step_s: setup.flight_step_s,
    };
    let r_max = setup.max_radius;
    let mut flight = fly_until_crossing(e_model, v0, t_out, &fp, setup.max_time, |p| {
        p.x * p.x + p.y * p.y - r_max * r_max
    });
    flight.mirror(setup.sense);

    // The truth's angles come from the world-frame velocity projected on the
    // local radial / tangential basis (not from the kinematics' own
    // accessors), so tests can hold the two against each other.
    let v_r = v0.dot(&r_hat);
    let v_t = v0.dot(&t_hat);
    let v_k = v0.z;
    let v_h = v_r.hypot(v_t);
    let e_world = pose.mirror_p(e_model);
    let truth = GranuleTruth {
        vane,
        t_out_s: t_out,
        theta_vane_deg: wrap(e_world.y.atan2(e_world.x).to_degrees(), 360.0),
        theta_out_deg: v_r.atan2(v_t).to_degrees(),
        omega_out_deg: v_k.atan2(v_h).to_degrees(),
        v_r: outlet.v_r,
        v_t: outlet.v_t,
        v_k: outlet.v_k,
        speed: v0.norm(),
        ejection_point_m: [e_world.x, e_world.y, e_world.z],
        diameter_m: diameter,
    };
    Drop::Thrown(Box::new(Granule {
        index,
        vane,
        diameter_m: diameter,
        reflectance,
        t_drop_s: t_drop,
        t_pickup_s: t_pickup,
        t_out_s: t_out,
        friction_vane: mu_v,
        friction_disc: mu_d,
        truth,
        pose,
        vane_path,
        flight,
    }))
}

/// Caps on the work of one simulation, so an absurd mass flow is a clear
/// error rather than an exhausted memory: drops simulated, and granules
/// kept (each holds its whole path, a few kilobytes).
const MAX_DROPS: usize = 4_000_000;
const MAX_KEPT: usize = 1_000_000;

/// What one drop contributes to [`simulate`].
enum Outcome {
    Stuck,
    Irrelevant,
    Kept(Box<Granule>),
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
    let block = (per_rev as i64).max(256);
    let k_hi = (window.end_s / slot).floor() as i64;
    let mut kept: Vec<Vec<Granule>> = Vec::new();
    let (mut stuck, mut drops, mut kept_count) = (0, 0usize, 0usize);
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
            .map(
                |k| match simulate_drop(&setup, k, (k_hi - k) as usize, k as f64 * slot, slot) {
                    Drop::Stuck => Outcome::Stuck,
                    Drop::Thrown(g) if g.overlaps(&window) => Outcome::Kept(g),
                    Drop::Thrown(_) => Outcome::Irrelevant,
                },
            )
            .collect();
        let mut this = Vec::new();
        for r in results {
            match r {
                Outcome::Stuck => stuck += 1,
                Outcome::Kept(g) => this.push(*g),
                Outcome::Irrelevant => {}
            }
        }
        kept_count += this.len();
        if kept_count > MAX_KEPT {
            return Err(too_much(&format!("{MAX_KEPT} granules in the window")));
        }
        empty_blocks = if this.is_empty() { empty_blocks + 1 } else { 0 };
        kept.push(this);
        top -= block;
    }
    // Blocks were produced newest first; drop order is oldest first.
    let mut granules: Vec<Granule> = kept.into_iter().rev().flatten().collect();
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
    let results: Vec<Drop> = (0..count)
        .into_par_iter()
        .map(|i| simulate_drop(&setup, i as i64, i, t0 + i as f64 * slot, slot))
        .collect();
    let mut granules = Vec::with_capacity(count);
    let mut stuck = 0;
    for r in results {
        match r {
            Drop::Stuck => stuck += 1,
            Drop::Thrown(g) => granules.push(*g),
        }
    }
    Ok(Simulation {
        granules,
        stuck,
        drops: count,
        window,
    })
}

#[cfg(test)]
mod tests;
