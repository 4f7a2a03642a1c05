//! Feed and pickup: one drop's random draws, the vane that picks it up, its
//! slide to the tip ([`to_tip`]) and its flight ([`simulate_drop`];
//! docs/model.md §2–5).

use std::f64::consts::TAU;

use model::flight::{FlightParams, fly_until_crossing};
use model::frame::Sense;
use model::kinematics::{OutletVelocity, outlet_from_relative_speed};
use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::granule::Granule;
use super::pose::DiscPose;
use super::vane::{VaneParams, VanePath, slide_counting};
use super::{GranuleTruth, wrap};
use crate::field::Ground;
use crate::scenario::{Material, Scenario};

/// Everything per-scenario the per-granule work shares.
pub(super) struct Setup {
    pub(super) omega: f64,
    pub(super) sense: Sense,
    pub(super) offset: f64,
    pub(super) cone: f64,
    pub(super) s_tip: f64,
    pub(super) step_vane_s: f64,
    /// Model-frame vane phases.
    pub(super) phases: Vec<f64>,
    pub(super) material: Material,
    pub(super) feed_r: (f64, f64),
    /// World-frame feed sector start and width, radians.
    pub(super) sector: (f64, f64),
    pub(super) g: f64,
    pub(super) air_density: f64,
    pub(super) wind_model: Vector3<f64>,
    pub(super) flight_step_s: f64,
    pub(super) max_radius: f64,
    pub(super) max_time: f64,
    pub(super) seed: u64,
    pub(super) geom: model::kinematics::VaneGeometry,
    /// The ground flight of `[field]`, when the scenario has one.
    pub(super) ground: Option<Ground>,
}

impl Setup {
    pub(super) fn new(s: &Scenario) -> Self {
        let omega = s.omega_rad_s();
        let sense = s.disc.sense;
        let offset = s.vane_offset_m();
        let cone = s.disc.cone_angle_deg.to_radians();
        let r_tip = s.disc.vane_radius_m;
        let s_tip = (r_tip * r_tip - offset * offset).sqrt() / cone.cos();
        let w = s.flight.wind_m_s;
        Setup {
            omega,
            sense,
            offset,
            cone,
            s_tip,
            step_vane_s: s.disc.step_deg.to_radians() / omega,
            phases: s
                .vane_offsets_rad()
                .iter()
                .map(|p| sense.mirror_angle(*p))
                .collect(),
            material: s.granules.resolve(),
            feed_r: (s.feed.radius_min_m, s.feed.radius_max_m),
            sector: (
                s.feed.sector_start_deg.to_radians(),
                s.feed.sector_width_deg.to_radians(),
            ),
            g: s.flight.gravity_m_s2,
            air_density: s.flight.air_density_kg_per_m3,
            wind_model: sense.mirror_vector(Vector3::from(w)),
            flight_step_s: s.flight.step_ms * 1e-3,
            max_radius: s.flight.max_radius_m,
            max_time: s.flight.max_time_s,
            seed: s.seed,
            geom: s.vane_geometry(),
            ground: s.field.map(|f| Ground::new(s, f)),
        }
    }

    /// Mean granule mass, kg (E[d³] of the normal, truncation neglected).
    pub(super) fn mean_mass(&self) -> f64 {
        self.material.mean_mass_kg()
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
pub(super) enum Drop {
    Stuck,
    Thrown(Box<Granule>),
}

/// A drop as it leaves its vane tip: its draws, its slide and its outlet
/// state in the model (ccw) frame, before any flight.
pub(super) struct AtTip {
    pub(super) vane: usize,
    pub(super) diameter: f64,
    reflectance: f64,
    t_drop: f64,
    t_pickup: f64,
    pub(super) t_out: f64,
    mu_v: f64,
    mu_d: f64,
    pub(super) pose: DiscPose,
    vane_path: VanePath,
    /// Ejection point and outlet velocity, model frame.
    pub(super) e_model: Point3<f64>,
    pub(super) v0: Vector3<f64>,
    outlet: OutletVelocity,
    r_hat: Vector3<f64>,
    t_hat: Vector3<f64>,
}

/// Drop `k`'s draws, pickup and slide to the tip, falling at
/// `slot_start + U · slot` (U from its stream), with the number of
/// integration steps it took (for the budget); `None` if it stays on the
/// disc.
pub(super) fn to_tip(setup: &Setup, k: i64, slot_start: f64, slot: f64) -> (Option<AtTip>, usize) {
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
    let psi = setup.sense.mirror_angle(psi_world);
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
    let (slid, vane_steps) = slide_counting(&params, s0);
    let Ok(vane_path) = slid else {
        return (None, vane_steps);
    };
    // The vane's phase at t = 0 such that β(t) = phase + ω t.
    let pose = DiscPose {
        omega: setup.omega,
        offset: setup.offset,
        cone: setup.cone,
        s_tip: setup.s_tip,
        phase: setup.phases[vane],
        sense: setup.sense,
    };
    let t_out = t_pickup + vane_path.duration_s();
    let u = vane_path.outlet_speed();
    let (e_model, _) = pose.state(t_out, setup.s_tip, u);
    let outlet = outlet_from_relative_speed(&setup.geom, setup.omega, u);
    let r_hat = Vector3::new(e_model.x, e_model.y, 0.0).normalize();
    let t_hat = Vector3::new(-r_hat.y, r_hat.x, 0.0);
    let v0 = outlet.v_r * r_hat + outlet.v_t * t_hat + Vector3::new(0.0, 0.0, outlet.v_k);
    let tip = AtTip {
        vane,
        diameter,
        reflectance,
        t_drop,
        t_pickup,
        t_out,
        mu_v,
        mu_d,
        pose,
        vane_path,
        e_model,
        v0,
        outlet,
        r_hat,
        t_hat,
    };
    (Some(tip), vane_steps)
}

/// Simulates drop `k`, falling at `slot_start + U · slot` (U from its
/// stream): to the tip, then its flight to the followed radius, with the
/// number of integration steps it took (for the budget).
pub(super) fn simulate_drop(
    setup: &Setup,
    k: i64,
    index: usize,
    slot_start: f64,
    slot: f64,
) -> (Drop, usize) {
    let (tip, vane_steps) = to_tip(setup, k, slot_start, slot);
    let Some(tip) = tip else {
        return (Drop::Stuck, vane_steps);
    };
    let m = &setup.material;
    let fp = FlightParams {
        drag_k_per_m: FlightParams::drag_k(
            setup.air_density,
            m.drag_coefficient,
            m.density_kg_per_m3,
            tip.diameter,
        ),
        g_m_s2: setup.g,
        wind_m_s: setup.wind_model,
        step_s: setup.flight_step_s,
    };
    let r_max = setup.max_radius;
    let (e_model, v0) = (tip.e_model, tip.v0);
    let mut flight = fly_until_crossing(e_model, v0, tip.t_out, &fp, setup.max_time, |p| {
        p.x * p.x + p.y * p.y - r_max * r_max
    });
    flight.mirror(setup.sense);

    // The truth's angles come from the world-frame velocity projected on the
    // local radial / tangential basis (not from the kinematics' own
    // accessors), so tests can hold the two against each other.
    let v_r = v0.dot(&tip.r_hat);
    let v_t = v0.dot(&tip.t_hat);
    let v_k = v0.z;
    let v_h = v_r.hypot(v_t);
    let pose = tip.pose;
    let e_world = pose.world_point(e_model);
    let v_world = pose.world_vector(v0);
    let truth = GranuleTruth {
        vane: tip.vane,
        t_out_s: tip.t_out,
        theta_vane_deg: wrap(e_world.y.atan2(e_world.x).to_degrees(), 360.0),
        theta_out_deg: v_r.atan2(v_t).to_degrees(),
        omega_out_deg: v_k.atan2(v_h).to_degrees(),
        v_r: tip.outlet.v_r,
        v_t: tip.outlet.v_t,
        v_k: tip.outlet.v_k,
        speed: v0.norm(),
        ejection_point_m: [e_world.x, e_world.y, e_world.z],
        diameter_m: tip.diameter,
    };
    let steps = vane_steps + flight.node_count();
    let granule = Box::new(Granule {
        index,
        vane: tip.vane,
        diameter_m: tip.diameter,
        reflectance: tip.reflectance,
        t_drop_s: tip.t_drop,
        t_pickup_s: tip.t_pickup,
        t_out_s: tip.t_out,
        friction_vane: tip.mu_v,
        friction_disc: tip.mu_d,
        truth,
        // Flown to the ground only once kept (`super::land_kept`).
        landing: None,
        velocity_out: v_world,
        pose,
        vane_path: tip.vane_path,
        flight,
    });
    (Drop::Thrown(granule), steps)
}
