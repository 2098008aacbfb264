//! The seed's discrete servo model (§7.1, eqs. 7.1–7.10).

use serde::{Deserialize, Serialize};

use crate::lanes::Lanes;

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
    params: ServoParams,
    /// The step T, s, and 1 / T.
    dt: f64,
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
        let qdd;
        (self.angle, self.velocity, self.load, qdd) = s.law(
            self.angle,
            self.velocity,
            self.load,
            reference,
            limits,
            load_torque,
        );
        qdd
    }
}

impl ServoStep {
    /// [`ServoState::step`] for `W` servos side by side: the law written in lanes, selections
    /// for its branches (the same bits, tested); angles, velocities and filtered loads in
    /// place, the accelerations returned.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(crate) fn step_lanes<const W: usize>(
        &self,
        angle: &mut Lanes<W>,
        velocity: &mut Lanes<W>,
        load: &mut Lanes<W>,
        reference: &Lanes<W>,
        (lo, hi): (&Lanes<W>, &Lanes<W>),
        load_torque: &Lanes<W>,
    ) -> Lanes<W> {
        let p = &self.params;
        let s = Lanes::<W>::splat;
        let zero = Lanes::<W>::default();
        let clamp = |x: &Lanes<W>, lo: &Lanes<W>, hi: &Lanes<W>| {
            let x = x.lt(lo).select(lo, x);
            x.gt(hi).select(hi, &x)
        };
        let reference = clamp(reference, lo, hi);
        let l = *load + (*load_torque - *load) * s(self.load_gain);
        // `max_speed`: negative speeds (and NaN) are zero.
        let w = s(p.speed_limit_rad_s) - s(p.speed_per_torque) * l.abs();
        let w_max = w.gt(&zero).select(&w, &zero);
        let omega_ref = clamp(&(s(p.c) * (reference - *angle)), &-w_max, &w_max);
        let omega_dot = s(p.b) * (omega_ref - *velocity);
        let w_next = *velocity + s(self.dt) * omega_dot;
        let th_next = *angle + s(self.dt) * w_next;
        let (below, above) = (th_next.le(lo), th_next.ge(hi));
        let th = below.select(lo, &above.select(hi, &th_next));
        let w = below.select(
            &w_next.lt(&zero).select(&zero, &w_next),
            &above.select(&w_next.gt(&zero).select(&zero, &w_next), &w_next),
        );
        let qdd = (w - *velocity) * s(self.rate);
        (*angle, *velocity, *load) = (th, w, l);
        qdd
    }

    /// The servo law: (angle, velocity, load) at k → at k + 1, and the acceleration (one servo;
    /// [`Self::step_lanes`] is the same law in lanes).
    #[inline(always)]
    fn law(
        &self,
        angle: f64,
        velocity: f64,
        load: f64,
        reference: f64,
        (lo, hi): (f64, f64),
        load_torque: f64,
    ) -> (f64, f64, f64, f64) {
        let (p, dt) = (&self.params, self.dt);
        let clamp = |x: f64, lo: f64, hi: f64| {
            let x = if x < lo { lo } else { x };
            if x > hi { hi } else { x }
        };
        let reference = clamp(reference, lo, hi);
        let load = load + (load_torque - load) * self.load_gain;
        let w_max = p.max_speed(load);
        // The load limits the speed the servo can reach: the velocity reference is clamped,
        // and the velocity follows it through the velocity loop's lag b.
        let omega_ref = clamp(p.c * (reference - angle), -w_max, w_max);
        let omega_dot = p.b * (omega_ref - velocity);
        let w_next = velocity + dt * omega_dot;
        // Semi-implicit Euler (θ from the new ω) rather than eq. 7.6's explicit θ(k) + T ω(k):
        // the body is integrated the same way, so the joint and body accelerations of a step
        // are the ones its positions show, and momentum balances exactly (the two differ by
        // T ω̇, 0.05 % of a typical stroke at T = 0.5 ms).
        let th_next = angle + dt * w_next;
        // At a stop the angle holds and the velocity cannot push further into it.
        let (below, above) = (th_next <= lo, th_next >= hi);
        let th = if below {
            lo
        } else if above {
            hi
        } else {
            th_next
        };
        let w = if below {
            if w_next < 0.0 { 0.0 } else { w_next }
        } else if above {
            if w_next > 0.0 { 0.0 } else { w_next }
        } else {
            w_next
        };
        (th, w, load, (w - velocity) * self.rate)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::FRAC_PI_2;

    proptest! {
        /// Six servos side by side against one at a time: inside the limits, at the stops,
        /// beyond the speed limit and under loads that stop the servo.
        #[test]
        fn the_lanes_are_each_servo(
            lanes in prop::array::uniform6((
                -2.0f64..2.0, -15.0f64..15.0, -1.5f64..1.5, -2.5f64..2.5, -1.5f64..1.5,
            )),
            dt in prop_oneof![Just(0.0005), Just(0.002)],
            steps in 1usize..5,
        ) {
            let s = ServoParams::default().at_step(dt);
            let (lo, hi) = (Lanes::splat(-FRAC_PI_2), Lanes::splat(FRAC_PI_2));
            let mut one: Vec<ServoState> = lanes
                .iter()
                .map(|&(a, v, l, _, _)| ServoState { angle: a.clamp(-1.6, 1.6), velocity: v, load: l })
                .collect();
            let get = |f: fn(&ServoState) -> f64, one: &[ServoState]| Lanes(std::array::from_fn(|i| f(&one[i])));
            let (mut a, mut v, mut l) = (get(|s| s.angle, &one), get(|s| s.velocity, &one), get(|s| s.load, &one));
            let reference = Lanes(lanes.map(|x| x.3));
            let torque = Lanes(lanes.map(|x| x.4));
            for _ in 0..steps {
                let qdd = s.step_lanes(&mut a, &mut v, &mut l, &reference, (&lo, &hi), &torque);
                for (i, servo) in one.iter_mut().enumerate() {
                    let want = servo.step(&s, reference.0[i], (lo.0[i], hi.0[i]), torque.0[i]);
                    prop_assert_eq!(qdd.0[i].to_bits(), want.to_bits());
                    prop_assert_eq!(a.0[i].to_bits(), servo.angle.to_bits());
                    prop_assert_eq!(v.0[i].to_bits(), servo.velocity.to_bits());
                    prop_assert_eq!(l.0[i].to_bits(), servo.load.to_bits());
                }
            }
        }
    }
}
