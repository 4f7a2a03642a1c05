//! Ballistic flight with quadratic drag (docs/model.md §5), with dense output.
//!
//! [`FlightParams`] holds the drag constant K, gravity, the wind and the RK4
//! step; [`fly_until`] integrates `dv/dt = −g k − K |v − w| (v − w)` from an
//! initial state until a stop predicate holds or a time limit passes, and
//! returns a [`FlightPath`]. The path stores the RK4 nodes and interpolates
//! between them with cubic Hermite polynomials: positions from (p, v) at the
//! nodes, velocities from (v, a), so both are continuous and accurate to the
//! integrator's order between nodes. The stop point is root-found inside the
//! last step and the path ends exactly there (no overshoot).

use nalgebra::{Point3, Vector3};

use crate::frame::Sense;

/// Air density at sea level and 15 °C, kg/m³: the default of every file
/// that flies granules (the scenario's `[flight]`, SPREAD.toml, the rig's
/// drag).
pub const STANDARD_AIR_DENSITY_KG_PER_M3: f64 = 1.2;

/// The constants of the flight equation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightParams {
    /// K = 3 ρ_air C_d / (4 ρ_p d), 1/m.
    pub drag_k_per_m: f64,
    /// Gravity, m/s².
    pub g_m_s2: f64,
    /// Wind velocity in the frame of integration, m/s.
    pub wind_m_s: Vector3<f64>,
    /// Fixed RK4 step, s.
    pub step_s: f64,
}

impl FlightParams {
    /// The drag constant of a sphere of diameter `diameter_m` and density
    /// `particle_density` in air of density `air_density` (docs/model.md §5).
    pub fn drag_k(
        air_density: f64,
        drag_coefficient: f64,
        particle_density: f64,
        diameter_m: f64,
    ) -> f64 {
        3.0 * air_density * drag_coefficient / (4.0 * particle_density * diameter_m)
    }

    /// Acceleration at velocity `v`.
    pub fn acceleration(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let rel = v - self.wind_m_s;
        Vector3::new(0.0, 0.0, -self.g_m_s2) - self.drag_k_per_m * rel.norm() * rel
    }

    /// One classical RK4 step of length `h` from `(p, v)`.
    fn rk4(&self, p: &Point3<f64>, v: &Vector3<f64>, h: f64) -> (Point3<f64>, Vector3<f64>) {
        let k1v = self.acceleration(v);
        let k1p = *v;
        let v2 = v + 0.5 * h * k1v;
        let k2v = self.acceleration(&v2);
        let k2p = v2;
        let v3 = v + 0.5 * h * k2v;
        let k3v = self.acceleration(&v3);
        let k3p = v3;
        let v4 = v + h * k3v;
        let k4v = self.acceleration(&v4);
        let k4p = v4;
        (
            p + h / 6.0 * (k1p + 2.0 * k2p + 2.0 * k3p + k4p),
            v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v),
        )
    }
}

/// One stored state of a flight.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Node {
    t: f64,
    p: Point3<f64>,
    v: Vector3<f64>,
    a: Vector3<f64>,
}

/// Why a flight ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlightEnd {
    /// The stop predicate became true (at the path's last point).
    Stopped,
    /// The time limit passed first.
    TimeLimit,
}

/// A flight path with dense output over `[t_start_s, t_end_s]`.
#[derive(Debug, Clone, PartialEq)]
pub struct FlightPath {
    nodes: Vec<Node>,
    end: FlightEnd,
}

/// Cubic Hermite interpolation on `[0, h]` of a function with values
/// `y0, y1` and derivatives `d0, d1` at the ends, at `tau`.
fn hermite(
    y0: &Vector3<f64>,
    d0: &Vector3<f64>,
    y1: &Vector3<f64>,
    d1: &Vector3<f64>,
    h: f64,
    tau: f64,
) -> Vector3<f64> {
    let x = tau / h;
    let x2 = x * x;
    let x3 = x2 * x;
    let h00 = 2.0 * x3 - 3.0 * x2 + 1.0;
    let h10 = x3 - 2.0 * x2 + x;
    let h01 = -2.0 * x3 + 3.0 * x2;
    let h11 = x3 - x2;
    h00 * y0 + (h10 * h) * d0 + h01 * y1 + (h11 * h) * d1
}

impl FlightPath {
    /// Time the flight starts, s.
    pub fn t_start_s(&self) -> f64 {
        self.nodes[0].t
    }

    /// Time the flight ends (stop point or time limit), s.
    pub fn t_end_s(&self) -> f64 {
        self.nodes[self.nodes.len() - 1].t
    }

    /// Why the flight ended.
    pub fn end(&self) -> FlightEnd {
        self.end
    }

    /// The last point: the root-found stop point, or the state at the time limit.
    pub fn end_point(&self) -> Point3<f64> {
        self.nodes[self.nodes.len() - 1].p
    }

    /// The velocity at the last point.
    pub fn end_velocity(&self) -> Vector3<f64> {
        self.nodes[self.nodes.len() - 1].v
    }

    /// Number of stored nodes (for diagnostics and benchmarks).
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// The interval index holding `t`, or `None` outside the path.
    fn locate(&self, t: f64) -> Option<usize> {
        if !(t >= self.t_start_s() && t <= self.t_end_s()) {
            return None;
        }
        if self.nodes.len() == 1 {
            return Some(0);
        }
        // The last node whose time is ≤ t, kept inside the interval range.
        let i = self.nodes.partition_point(|n| n.t <= t);
        Some(i.saturating_sub(1).min(self.nodes.len() - 2))
    }

    /// Position at time `t_s`, or `None` outside `[t_start_s, t_end_s]`.
    pub fn position_at(&self, t_s: f64) -> Option<Point3<f64>> {
        let i = self.locate(t_s)?;
        if self.nodes.len() == 1 {
            return Some(self.nodes[0].p);
        }
        let (a, b) = (&self.nodes[i], &self.nodes[i + 1]);
        let h = b.t - a.t;
        Some(Point3::from(hermite(
            &a.p.coords,
            &a.v,
            &b.p.coords,
            &b.v,
            h,
            t_s - a.t,
        )))
    }

    /// Velocity at time `t_s`, or `None` outside `[t_start_s, t_end_s]`.
    pub fn velocity_at(&self, t_s: f64) -> Option<Vector3<f64>> {
        let i = self.locate(t_s)?;
        if self.nodes.len() == 1 {
            return Some(self.nodes[0].v);
        }
        let (a, b) = (&self.nodes[i], &self.nodes[i + 1]);
        let h = b.t - a.t;
        Some(hermite(&a.v, &a.a, &b.v, &b.a, h, t_s - a.t))
    }

    /// The stored nodes' positions (for drawing polylines and for tests).
    pub fn node_positions(&self) -> impl Iterator<Item = (f64, Point3<f64>)> + '_ {
        self.nodes.iter().map(|n| (n.t, n.p))
    }

    /// The same path for a disc of the given sense: flown in the model's ccw
    /// frame, a cw disc's path is its mirror image (docs/model.md §1).
    pub fn mirror(&mut self, sense: Sense) {
        for n in &mut self.nodes {
            n.p = sense.mirror_point(n.p);
            n.v = sense.mirror_vector(n.v);
            n.a = sense.mirror_vector(n.a);
        }
    }
}

/// Flies from `(p0, v0)` at `t0_s` until `stop(position)` holds or
/// `max_time_s` (a duration, from `t0_s`) has passed. The crossing of the
/// stop predicate is bisected inside the last step on the dense output, and
/// the final node is then an exact RK4 step of that length, so the path ends
/// at the stop point without overshooting. If `stop(p0)` already holds the
/// path is the single initial point.
pub fn fly_until(
    p0: Point3<f64>,
    v0: Vector3<f64>,
    t0_s: f64,
    params: &FlightParams,
    max_time_s: f64,
    stop: impl Fn(&Point3<f64>) -> bool,
) -> FlightPath {
    integrate(p0, v0, t0_s, params, max_time_s, &stop, |last, next, h| {
        // Bisection to ~1e-13 of the step: at tens of m/s that places the
        // stop point to picometres.
        let (mut lo, mut hi) = (0.0, h);
        while hi - lo > 1e-13 * h {
            let mid = 0.5 * (lo + hi);
            let p = hermite(&last.p.coords, &last.v, &next.p.coords, &next.v, h, mid);
            if stop(&Point3::from(p)) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        hi
    })
}

/// Like [`fly_until`], for a stop condition given as a smooth function:
/// the flight stops where `crossing(position)` first becomes ≥ 0, and that
/// point is root-found with a bracketing secant (Illinois) method, a few
/// evaluations instead of a bisection's forty. Use it when the condition
/// has a natural signed distance (a radius, a plane).
pub fn fly_until_crossing(
    p0: Point3<f64>,
    v0: Vector3<f64>,
    t0_s: f64,
    params: &FlightParams,
    max_time_s: f64,
    crossing: impl Fn(&Point3<f64>) -> f64,
) -> FlightPath {
    let stop = |p: &Point3<f64>| crossing(p) >= 0.0;
    integrate(p0, v0, t0_s, params, max_time_s, &stop, |last, next, h| {
        let f = |tau: f64| {
            crossing(&Point3::from(hermite(
                &last.p.coords,
                &last.v,
                &next.p.coords,
                &next.v,
                h,
                tau,
            )))
        };
        crate::roots::bracketed_root(
            f,
            (0.0, crossing(&last.p)),
            (h, crossing(&next.p)),
            1e-13 * h,
        )
    })
}

/// The shared RK4 loop; `locate(last, next, h)` returns the stop time
/// inside a step whose end satisfies `stop` and whose start does not.
fn integrate(
    p0: Point3<f64>,
    v0: Vector3<f64>,
    t0_s: f64,
    params: &FlightParams,
    max_time_s: f64,
    stop: &dyn Fn(&Point3<f64>) -> bool,
    locate: impl Fn(&Node, &Node, f64) -> f64,
) -> FlightPath {
    let node = |t: f64, p: Point3<f64>, v: Vector3<f64>| Node {
        t,
        p,
        v,
        a: params.acceleration(&v),
    };
    let mut nodes = Vec::new();
    nodes.push(node(t0_s, p0, v0));
    if stop(&p0) {
        return FlightPath {
            nodes,
            end: FlightEnd::Stopped,
        };
    }
    let h_nominal = params.step_s.max(1e-9);
    let t_limit = t0_s + max_time_s.max(0.0);
    let steps_max = (max_time_s / h_nominal).ceil() as usize + 1;
    for _ in 0..steps_max {
        let last = nodes[nodes.len() - 1];
        let remaining = t_limit - last.t;
        if remaining <= 0.0 {
            break;
        }
        let h = h_nominal.min(remaining);
        let (p1, v1) = params.rk4(&last.p, &last.v, h);
        let next = node(last.t + h, p1, v1);
        if stop(&p1) {
            // The crossing is found on the Hermite interpolant of this step,
            // which is accurate to the integrator's order; the final node is
            // then an exact RK4 step of that length from `last`.
            let tau = locate(&last, &next, h);
            let (pe, ve) = params.rk4(&last.p, &last.v, tau);
            nodes.push(node(last.t + tau, pe, ve));
            nodes.shrink_to_fit();
            return FlightPath {
                nodes,
                end: FlightEnd::Stopped,
            };
        }
        nodes.push(next);
    }
    nodes.shrink_to_fit();
    FlightPath {
        nodes,
        end: FlightEnd::TimeLimit,
    }
}

/// Where and when a flight meets the ground.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Landing {
    /// The landing point (its `z` is the ground's height).
    pub point: Point3<f64>,
    /// Flight time from the start, s.
    pub t_s: f64,
    /// Velocity at impact.
    pub velocity: Vector3<f64>,
}

/// Flies from `(p0, v0)` until the height falls to `ground_z_m`, and
/// returns the landing (docs/model.md §5). Unlike [`fly_until`] it keeps
/// no path, so a million granules cost no memory: the same RK4 steps, and
/// the crossing root-found on the step's Hermite interpolant and then
/// reached by an exact RK4 step. `None` when the granule is still in the
/// air after `max_time_s` (or starts below the ground).
pub fn land(
    p0: Point3<f64>,
    v0: Vector3<f64>,
    params: &FlightParams,
    ground_z_m: f64,
    max_time_s: f64,
) -> Option<Landing> {
    if p0.z.is_nan() || p0.z < ground_z_m {
        return None;
    }
    let h_nominal = params.step_s.max(1e-9);
    let (mut t, mut p, mut v) = (0.0, p0, v0);
    while t < max_time_s {
        let h = h_nominal.min(max_time_s - t);
        let (p1, v1) = params.rk4(&p, &v, h);
        if p1.z <= ground_z_m {
            let height = |tau: f64| hermite(&p.coords, &v, &p1.coords, &v1, h, tau).z - ground_z_m;
            let tau = crate::roots::bracketed_root(
                |tau| -height(tau),
                (0.0, -(p.z - ground_z_m)),
                (h, -(p1.z - ground_z_m)),
                1e-13 * h,
            );
            let (pe, ve) = params.rk4(&p, &v, tau);
            return Some(Landing {
                point: Point3::new(pe.x, pe.y, ground_z_m),
                t_s: t + tau,
                velocity: ve,
            });
        }
        (t, p, v) = (t + h, p1, v1);
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(k: f64, h: f64) -> FlightParams {
        FlightParams {
            drag_k_per_m: k,
            g_m_s2: 9.81,
            wind_m_s: Vector3::zeros(),
            step_s: h,
        }
    }

    #[test]
    fn no_drag_is_a_parabola_everywhere() {
        // Without drag RK4 is exact for a quadratic, and the Hermite cubic
        // reproduces a parabola exactly: the dense output equals the closed form.
        let p = params(0.0, 1e-3);
        let p0 = Point3::new(0.3, -0.1, 0.0);
        let v0 = Vector3::new(20.0, 5.0, 3.0);
        let path = fly_until(p0, v0, 0.2, &p, 0.05, |_| false);
        assert_eq!(path.end(), FlightEnd::TimeLimit);
        assert!((path.t_end_s() - 0.25).abs() < 1e-12);
        for i in 0..=97 {
            let t = 0.2 + 0.05 * i as f64 / 97.0;
            let dt = t - 0.2;
            let want = p0 + v0 * dt + Vector3::new(0.0, 0.0, -0.5 * 9.81 * dt * dt);
            let got = path.position_at(t).unwrap();
            assert!((got - want).norm() < 1e-12, "t = {t}: {got} vs {want}");
            let vwant = v0 + Vector3::new(0.0, 0.0, -9.81 * dt);
            assert!((path.velocity_at(t).unwrap() - vwant).norm() < 1e-10);
        }
        assert!(path.position_at(0.19).is_none());
        assert!(path.position_at(0.2501).is_none());
    }

    #[test]
    fn horizontal_drag_only_matches_closed_form() {
        // g = 0, motion along x: dv/dt = −K v², so v = v0 / (1 + K v0 t) and
        // x = ln(1 + K v0 t) / K. Dense output must match to ~1e-6 m.
        // A 2 ms step, twice the scenario default.
        let mut p = params(0.07, 2e-3);
        p.g_m_s2 = 0.0;
        let v0 = 35.0;
        let path = fly_until(
            Point3::origin(),
            Vector3::new(v0, 0.0, 0.0),
            0.0,
            &p,
            0.04,
            |_| false,
        );
        let k = 0.07;
        for i in 0..=333 {
            let t = 0.04 * i as f64 / 333.0;
            let x = (1.0 + k * v0 * t).ln() / k;
            let got = path.position_at(t).unwrap();
            assert!((got.x - x).abs() < 1e-6, "t = {t}: {} vs {x}", got.x);
            let v = v0 / (1.0 + k * v0 * t);
            assert!((path.velocity_at(t).unwrap().x - v).abs() < 1e-5);
        }
    }

    #[test]
    fn dense_output_matches_a_fine_reference_anywhere() {
        // Gravity and drag together: the default 1 ms step's dense output
        // against nodes of a 1/16 ms integration, at times between nodes.
        let k = FlightParams::drag_k(1.2, 0.5, 1990.0, 2.4e-3);
        let coarse = params(k, 1e-3);
        let fine = params(k, 1e-3 / 16.0);
        let (p0, v0) = (
            Point3::new(0.0, -0.391, 0.0),
            Vector3::new(-33.0, -12.0, 2.2),
        );
        let a = fly_until(p0, v0, 0.01, &coarse, 0.06, |_| false);
        let b = fly_until(p0, v0, 0.01, &fine, 0.06, |_| false);
        let mut worst: f64 = 0.0;
        for (t, pb) in b.node_positions() {
            worst = worst.max((a.position_at(t).unwrap() - pb).norm());
        }
        assert!(worst < 1e-6, "worst {worst:e} m");
    }

    #[test]
    fn wind_carries_a_granule_at_rest() {
        // No gravity, released at rest in a steady wind: the relative
        // velocity obeys dw/dt = −K |w| w, so v = W − W / (1 + K W t).
        let mut p = params(0.08, 1e-3);
        p.g_m_s2 = 0.0;
        p.wind_m_s = Vector3::new(0.0, 5.0, 0.0);
        let path = fly_until(Point3::origin(), Vector3::zeros(), 0.0, &p, 0.5, |_| false);
        for t in [0.05, 0.2, 0.5] {
            let want = 5.0 - 5.0 / (1.0 + 0.08 * 5.0 * t);
            let got = path.velocity_at(t).unwrap();
            assert!(
                (got.y - want).abs() < 1e-7 && got.x.abs() < 1e-15,
                "{got} vs {want}"
            );
        }
    }

    #[test]
    fn crossing_version_agrees_with_the_predicate_version() {
        let p = params(0.06, 1e-3);
        let (p0, v0) = (Point3::new(0.39, 0.0, 0.0), Vector3::new(12.0, 33.0, 2.0));
        let a = fly_until(p0, v0, 0.0, &p, 1.0, |q| q.x.hypot(q.y) >= 1.0);
        let b = fly_until_crossing(p0, v0, 0.0, &p, 1.0, |q| q.x * q.x + q.y * q.y - 1.0);
        assert_eq!(b.end(), FlightEnd::Stopped);
        assert!((a.t_end_s() - b.t_end_s()).abs() < 1e-12);
        assert!((a.end_point() - b.end_point()).norm() < 1e-10);
        let r = b.end_point().x.hypot(b.end_point().y);
        assert!((r - 1.0).abs() < 1e-10, "r = {r}");
    }

    #[test]
    fn stops_exactly_at_the_radius() {
        let p = params(0.06, 5e-4);
        let path = fly_until(
            Point3::new(0.39, 0.0, 0.0),
            Vector3::new(12.0, 33.0, 2.0),
            0.0,
            &p,
            1.0,
            |q| q.x.hypot(q.y) >= 1.0,
        );
        assert_eq!(path.end(), FlightEnd::Stopped);
        let r = path.end_point().x.hypot(path.end_point().y);
        assert!((r - 1.0).abs() < 1e-9, "r = {r}");
    }

    #[test]
    fn drag_free_landing_is_the_closed_form() {
        // R = v_h / g · (v_z + √(v_z² + 2 g h)), t = (v_z + √(v_z² + 2 g h)) / g.
        let p = params(0.0, 5e-3);
        for &(vh, vz, h) in &[(30.0, 2.0, 0.8), (12.0, -1.5, 1.0), (45.0, 5.0, 0.7)] {
            let g: f64 = 9.81;
            let t = (vz + (vz * vz + 2.0 * g * h).sqrt()) / g;
            let dir = Vector3::new(0.6, 0.8, 0.0);
            let v0 = dir * vh + Vector3::new(0.0, 0.0, vz);
            let l = land(Point3::new(0.1, -0.2, 0.0), v0, &p, -h, 10.0).unwrap();
            assert!((l.t_s - t).abs() < 1e-9, "{} vs {t}", l.t_s);
            let r = ((l.point.x - 0.1).powi(2) + (l.point.y + 0.2).powi(2)).sqrt();
            assert!((r - vh * t).abs() < 1e-8, "{r} vs {}", vh * t);
            assert_eq!(l.point.z, -h);
        }
    }

    #[test]
    fn landing_with_drag_agrees_with_the_stored_path() {
        // The same flight by the path-keeping integrator, stopped at the ground.
        let p = params(0.03, 2e-3);
        let (p0, v0) = (Point3::new(0.0, 0.0, 0.0), Vector3::new(25.0, 10.0, 3.0));
        let l = land(p0, v0, &p, -0.8, 10.0).unwrap();
        let path = fly_until_crossing(p0, v0, 0.0, &p, 10.0, |q| -0.8 - q.z);
        assert!((path.t_end_s() - l.t_s).abs() < 1e-9);
        assert!((path.end_point() - l.point).norm() < 1e-7);
        // Drag shortens the drag-free range.
        let free = land(p0, v0, &params(0.0, 2e-3), -0.8, 10.0).unwrap();
        assert!(l.point.coords.xy().norm() < 0.8 * free.point.coords.xy().norm());
        assert!(land(p0, v0, &p, -0.8, 0.05).is_none());
    }
}
