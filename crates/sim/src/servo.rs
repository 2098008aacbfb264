//! The seed's discrete servo model (§7.1, eqs. 7.1–7.10).

use serde::{Deserialize, Serialize};

/// Parameters of one servo (Hitec HS-645MG, fitted in §7.1.3 and App. F).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoParams {
    /// Velocity-loop gain b, 1/s (eq. 7.13).
    pub b: f64,
    /// Position-loop gain c, 1/s (eq. 7.14).
    pub c: f64,
    /// No-load speed limit, rad/s (eq. 7.10's intercept).
    pub speed_limit_rad_s: f64,
    /// Loss of speed per N·m of load, rad/s per N·m (eq. 7.10's slope).
    pub speed_per_torque: f64,
    /// Time constant of the low-pass filter on the load torque that feeds the speed limit, s.
    ///
    /// The seed feeds the Newton–Euler torque straight back (App. G.2.3) and reports that the
    /// loop chatters: a speed clamp makes a large deceleration, whose inertial torque lowers the
    /// limit further, and so on. A real servo senses its load through its motor current, which
    /// cannot change faster than the winding's electrical and the gear train's mechanical lag;
    /// a 10 ms filter models that and breaks the algebraic loop.
    pub load_filter_s: f64,
}

impl Default for ServoParams {
    fn default() -> Self {
        Self {
            b: 216.6769,
            c: 36.6290,
            speed_limit_rad_s: 7.1574,
            speed_per_torque: 8.2921,
            load_filter_s: 0.01,
        }
    }
}

impl ServoParams {
    /// Speed limit under a load torque (eq. 7.10), never negative: a servo loaded beyond
    /// `speed_limit / speed_per_torque` (0.86 N·m for the seed's fit) stalls and holds.
    pub fn max_speed(&self, load_torque: f64) -> f64 {
        (self.speed_limit_rad_s - self.speed_per_torque * load_torque.abs()).max(0.0)
    }

    /// Largest modulus of the eigenvalues of the unconstrained discrete model at step `dt`
    /// (eq. 7.11 reduced to θ, ω): below 1 the model is stable at that step.
    pub fn spectral_radius(&self, dt: f64) -> f64 {
        // ωₖ₊₁ = ωₖ + T b (c (θ_ref − θₖ) − ωₖ), θₖ₊₁ = θₖ + T ωₖ₊₁:
        // [θ; ω]ₖ₊₁ = [[1 − T² b c, T (1 − T b)], [−T b c, 1 − T b]] [θ; ω]ₖ
        let (tb, tbc) = (dt * self.b, dt * self.b * self.c);
        let (a, b, c, d) = (1.0 - dt * tbc, dt * (1.0 - tb), -tbc, 1.0 - tb);
        let tr = a + d;
        let det = a * d - b * c;
        let disc = tr * tr / 4.0 - det;
        if disc >= 0.0 {
            let s = disc.sqrt();
            (tr / 2.0 + s).abs().max((tr / 2.0 - s).abs())
        } else {
            det.sqrt()
        }
    }
}

/// State of one servo: angle, angular velocity and the filtered load torque.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ServoState {
    pub angle: f64,
    pub velocity: f64,
    /// Load torque as the speed limit sees it (low-passed), N·m.
    pub load: f64,
}

impl ServoState {
    /// At rest at `angle`.
    pub fn at(angle: f64) -> Self {
        Self {
            angle,
            velocity: 0.0,
            load: 0.0,
        }
    }
}

/// A servo's parameters at a fixed step, with the step's constants worked out once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoStep {
    pub params: ServoParams,
    /// The step T, s, and 1 / T.
    pub dt: f64,
    rate: f64,
    /// Gain of the load filter over one step, T / (τ + T).
    load_gain: f64,
}

impl ServoParams {
    /// These parameters at step `dt` (s).
    pub fn at_step(&self, dt: f64) -> ServoStep {
        ServoStep {
            params: *self,
            dt,
            rate: 1.0 / dt,
            load_gain: dt / (self.load_filter_s.max(0.0) + dt),
        }
    }
}

impl ServoState {
    /// One step of eqs. 7.1–7.9: velocity reference from the angle error, acceleration from
    /// the velocity error, then ω and θ; the reference and the angle are clamped
    /// to `limits`, the speed to the load-dependent limit. Returns the joint acceleration
    /// actually realised over the step, `(ω(k+1) − ω(k)) / T`.
    pub fn step(
        &mut self,
        s: &ServoStep,
        reference: f64,
        limits: (f64, f64),
        load_torque: f64,
    ) -> f64 {
        let (p, dt) = (&s.params, s.dt);
        let reference = reference.clamp(limits.0, limits.1);
        self.load += (load_torque - self.load) * s.load_gain;
        let w_max = p.max_speed(self.load);
        // The load limits the speed the servo can reach: the velocity reference is clamped,
        // and the velocity follows it through the velocity loop's lag b.
        let omega_ref = (p.c * (reference - self.angle)).clamp(-w_max, w_max);
        let omega_dot = p.b * (omega_ref - self.velocity);
        let mut w_next = self.velocity + dt * omega_dot;
        // Semi-implicit Euler (θ from the new ω) rather than eq. 7.6's explicit θ(k) + T ω(k):
        // the body is integrated the same way, so the joint and body accelerations of a step
        // are the ones its positions show, and momentum balances exactly (the two differ by
        // T ω̇, 0.05 % of a typical stroke at T = 0.5 ms).
        let mut th_next = self.angle + dt * w_next;
        if th_next <= limits.0 {
            th_next = limits.0;
            w_next = w_next.max(0.0);
        } else if th_next >= limits.1 {
            th_next = limits.1;
            w_next = w_next.min(0.0);
        }
        let qdd = (w_next - self.velocity) * s.rate;
        self.angle = th_next;
        self.velocity = w_next;
        qdd
    }
}
