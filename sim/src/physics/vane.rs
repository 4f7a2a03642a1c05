//! Sliding along one straight vane in the disc frame (docs/model.md §3).
//!
//! [`VaneParams`] holds the constants of the sliding equation for one
//! granule; [`slide`] integrates it with fixed-step RK4 from rest at a given
//! distance along the vane to the tip and returns a [`VanePath`] (dense
//! output of `s(t)`), or `None` if the granule never gets going.
//!
//! The coordinate is `s`, the distance along the vane measured from the foot
//! of the perpendicular from the axle (so the horizontal abscissa along `h`
//! is `ℓ = s cos Ω` and the height is `z = (s − s_tip) sin Ω`, the tip lying
//! in the ejection plane). The vane normal force `N_v` changes sign when a
//! backward-pitched vane (r_p > 0) has accelerated the granule past
//! `ṡ = ω r_p / (2 cos Ω)`; the friction term `μ_v |N_v|` has a kink there,
//! so the integration steps exactly onto that instant to keep RK4's order.

/// The constants of the sliding equation for one granule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VaneParams {
    /// ω, rad/s (magnitude; the model turns ccw).
    pub omega: f64,
    /// Ω, rad.
    pub cone: f64,
    /// r_p, m.
    pub offset: f64,
    /// μ_v.
    pub mu_vane: f64,
    /// μ_d.
    pub mu_disc: f64,
    /// g, m/s².
    pub g: f64,
    /// Distance along the vane of the tip, m.
    pub s_tip: f64,
    /// RK4 step, s.
    pub step_s: f64,
}

impl VaneParams {
    /// Vane normal force per unit mass, along +t (docs/model.md §3).
    pub fn normal_vane(&self, sdot: f64) -> f64 {
        Sliding::new(self).normal_vane(sdot)
    }

    /// Disc normal force per unit mass, along n_d.
    pub fn normal_disc(&self, s: f64) -> f64 {
        Sliding::new(self).normal_disc(s)
    }

    /// s̈ while sliding outward.
    pub fn accel(&self, s: f64, sdot: f64) -> f64 {
        Sliding::new(self).accel(s, sdot)
    }
}

/// The sliding equation with its constants folded, so the inner loop does
/// no trigonometry: s̈ = a_s s − c − μ_v |b ṡ − n0|, where the disc friction
/// μ_d (g cos Ω + ω² s cos Ω sin Ω) is folded into `a_s` and `c`.
#[derive(Debug, Clone, Copy)]
struct Sliding {
    /// 2 ω cos Ω.
    b: f64,
    /// ω² r_p.
    n0: f64,
    /// ω² cos Ω (cos Ω − μ_d sin Ω).
    a_s: f64,
    /// g (sin Ω + μ_d cos Ω).
    c: f64,
    mu_vane: f64,
    /// g cos Ω and ω² cos Ω sin Ω, for the disc normal force.
    nd0: f64,
    nd1: f64,
}

impl Sliding {
    fn new(p: &VaneParams) -> Self {
        let (so, co) = p.cone.sin_cos();
        let w2 = p.omega * p.omega;
        Sliding {
            b: 2.0 * p.omega * co,
            n0: w2 * p.offset,
            a_s: w2 * co * (co - p.mu_disc * so),
            c: p.g * (so + p.mu_disc * co),
            mu_vane: p.mu_vane,
            nd0: p.g * co,
            nd1: w2 * co * so,
        }
    }

    fn normal_vane(&self, sdot: f64) -> f64 {
        self.b * sdot - self.n0
    }

    fn normal_disc(&self, s: f64) -> f64 {
        self.nd0 + self.nd1 * s
    }

    fn accel(&self, s: f64, sdot: f64) -> f64 {
        self.a_s * s - self.c - self.mu_vane * self.normal_vane(sdot).abs()
    }

    fn rk4(&self, s: f64, v: f64, h: f64) -> (f64, f64) {
        let a1 = self.accel(s, v);
        let (s2, v2) = (s + 0.5 * h * v, v + 0.5 * h * a1);
        let a2 = self.accel(s2, v2);
        let (s3, v3) = (s + 0.5 * h * v2, v + 0.5 * h * a2);
        let a3 = self.accel(s3, v3);
        let (s4, v4) = (s + h * v3, v + h * a3);
        let a4 = self.accel(s4, v4);
        (
            s + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4),
            v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
        )
    }

    /// Finds `τ ∈ (0, h]` with `event(rk4(s, v, τ)) = 0`, given that the
    /// event function changes sign over the full step. Illinois-modified
    /// regula falsi: bracketing, so it cannot leave the step, and
    /// superlinear on these smooth one-step maps.
    fn step_to_event(&self, s: f64, v: f64, h: f64, event: impl Fn(f64, f64) -> f64) -> f64 {
        let f_at = |tau: f64| {
            let (s1, v1) = self.rk4(s, v, tau);
            event(s1, v1)
        };
        model::roots::bracketed_root(
            f_at,
            (0.0, event(s, v)),
            (h, f_at(h)),
            4.0 * f64::EPSILON * h,
        )
    }
}

/// One stored state on the vane: time since pickup, `s`, `ṡ`, `s̈`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Node {
    t: f64,
    s: f64,
    v: f64,
    a: f64,
}

/// Dense output of the slide along the vane, times relative to pickup.
#[derive(Debug, Clone, PartialEq)]
pub struct VanePath {
    nodes: Vec<Node>,
}

impl VanePath {
    /// Time from pickup to the tip, s.
    pub fn duration_s(&self) -> f64 {
        self.nodes[self.nodes.len() - 1].t
    }

    /// Relative speed `u = ṡ` at the tip, m/s.
    pub fn outlet_speed(&self) -> f64 {
        self.nodes[self.nodes.len() - 1].v
    }

    /// `s` at the tip (equals `s_tip` to rounding).
    pub fn outlet_s(&self) -> f64 {
        self.nodes[self.nodes.len() - 1].s
    }

    /// Number of stored nodes.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// The stored `(t, s, ṡ)` (for tests).
    pub fn states(&self) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
        self.nodes.iter().map(|n| (n.t, n.s, n.v))
    }

    /// `(s, ṡ)` at time `tau` after pickup, or `None` outside the slide.
    pub fn state_at(&self, tau: f64) -> Option<(f64, f64)> {
        if !(tau >= 0.0 && tau <= self.duration_s()) {
            return None;
        }
        if self.nodes.len() == 1 {
            return Some((self.nodes[0].s, self.nodes[0].v));
        }
        let i = self
            .nodes
            .partition_point(|n| n.t <= tau)
            .saturating_sub(1)
            .min(self.nodes.len() - 2);
        let (a, b) = (&self.nodes[i], &self.nodes[i + 1]);
        let h = b.t - a.t;
        let x = (tau - a.t) / h;
        let (x2, x3) = (x * x, x * x * x);
        let h00 = 2.0 * x3 - 3.0 * x2 + 1.0;
        let h10 = x3 - 2.0 * x2 + x;
        let h01 = -2.0 * x3 + 3.0 * x2;
        let h11 = x3 - x2;
        let s = h00 * a.s + h10 * h * a.v + h01 * b.s + h11 * h * b.v;
        let v = h00 * a.v + h10 * h * a.a + h01 * b.v + h11 * h * b.a;
        Some((s, v))
    }
}

/// Bytes of one stored node of a [`VanePath`].
pub const NODE_BYTES: usize = std::mem::size_of::<Node>();

/// Why a granule never reached the tip.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stuck {
    /// At rest, the drive cannot overcome static friction (or points inward).
    AtRest,
    /// It started, then friction brought it back to rest. The model keeps
    /// one friction coefficient for sliding and sticking, so a granule that
    /// stops is counted as stuck rather than restarted.
    Stopped,
    /// It was still on the vane after the time limit.
    TooSlow,
}

/// Slides from rest at `s0` to the tip. Returns the path, or why the
/// granule stays on the disc.
pub fn slide(params: &VaneParams, s0: f64) -> Result<VanePath, Stuck> {
    slide_counting(params, s0).0
}

/// [`slide`], with the number of RK4 steps it took (a stuck granule's
/// work counts toward the simulation's budget too).
pub fn slide_counting(params: &VaneParams, s0: f64) -> (Result<VanePath, Stuck>, usize) {
    let mut steps = 0;
    let result = slide_steps(params, s0, &mut steps);
    (result, steps)
}

fn slide_steps(params: &VaneParams, s0: f64, steps: &mut usize) -> Result<VanePath, Stuck> {
    let eq = Sliding::new(params);
    let p = params;
    let node = |t: f64, s: f64, v: f64| Node {
        t,
        s,
        v,
        a: eq.accel(s, v),
    };
    let first = node(0.0, s0, 0.0);
    if s0 >= p.s_tip {
        return Ok(VanePath { nodes: vec![first] });
    }
    if first.a <= 0.0 {
        return Err(Stuck::AtRest);
    }
    let mut nodes = Vec::new();
    nodes.push(first);
    let h = p.step_s;
    // About 100 revolutions: anything slower is not a spreader any more.
    let max_steps = (200.0 * std::f64::consts::PI / (p.omega * h)).ceil() as usize + 16;
    let kink_speed = p.omega * p.offset / (2.0 * p.cone.cos());
    let mut kink_done = false;
    for _ in 0..max_steps {
        *steps += 1;
        let last = nodes[nodes.len() - 1];
        let (s1, v1) = eq.rk4(last.s, last.v, h);
        if s1 >= p.s_tip {
            let tau = eq.step_to_event(last.s, last.v, h, |s, _| s - p.s_tip);
            // Rounding may leave the stepped `s` a hair off the tip: the tip
            // is the definition of the outlet, so the node is pinned there.
            let (_, ve) = eq.rk4(last.s, last.v, tau);
            nodes.push(node(last.t + tau, p.s_tip, ve));
            nodes.shrink_to_fit();
            return Ok(VanePath { nodes });
        }
        if v1 <= 0.0 {
            return Err(Stuck::Stopped);
        }
        // Step exactly onto the sign change of N_v, where |N_v| has a kink.
        if !kink_done && kink_speed > 0.0 && (last.v - kink_speed) * (v1 - kink_speed) < 0.0 {
            let tau = eq.step_to_event(last.s, last.v, h, |_, v| v - kink_speed);
            let (sk, vk) = eq.rk4(last.s, last.v, tau);
            kink_done = true;
            if tau > 0.0 && sk < p.s_tip {
                nodes.push(node(last.t + tau, sk, vk));
                continue;
            }
        }
        nodes.push(node(last.t + h, s1, v1));
    }
    Err(Stuck::TooSlow)
}
