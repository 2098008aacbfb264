//! Gait patterns as data: when in the cycle each leg starts its swing, and the duty factor (the
//! fraction of the cycle a leg is on the ground). A new pattern is a table, not code.

use hexapod_kinematics::LegId;
use serde::{Deserialize, Serialize};

/// A periodic leg-coordination pattern.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pattern {
    /// Fraction of the cycle each leg is in stance, in (0, 1).
    pub duty: f64,
    /// When each leg lifts off, as a fraction of the cycle in [0, 1), in the order
    /// L1, L2, L3, R1, R2, R3.
    pub swing_start: [f64; 6],
}

/// Pattern errors.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PatternError {
    #[error("duty factor must be in (0, 1), found {0}")]
    Duty(f64),
    #[error("swing start of leg {leg} must be in [0, 1), found {value}")]
    SwingStart { leg: LegId, value: f64 },
    #[error(
        "the pattern has {count} legs in the air at {phase:.3} of the cycle; at most 3 keeps a \
         support triangle"
    )]
    TooManyInAir { count: usize, phase: f64 },
    #[error("unknown gait pattern `{0}` (known: tripod, ripple, wave)")]
    Unknown(String),
}

impl Pattern {
    /// Tripod (§17.2.1): {L1, L3, R2} and {R1, R3, L2} alternate, half a cycle each.
    pub const TRIPOD: Pattern = Pattern {
        duty: 0.5,
        swing_start: [0.0, 0.5, 0.0, 0.5, 0.0, 0.5],
    };
    /// Ripple (§16): each side a back-to-front wave of thirds, the sides half a cycle apart;
    /// two legs in the air at a time.
    pub const RIPPLE: Pattern = Pattern {
        duty: 2.0 / 3.0,
        swing_start: [2.0 / 3.0, 1.0 / 3.0, 0.0, 1.0 / 6.0, 5.0 / 6.0, 0.5],
    };
    /// Wave (§16): one leg at a time, back to front, right side then left.
    pub const WAVE: Pattern = Pattern {
        duty: 5.0 / 6.0,
        swing_start: [5.0 / 6.0, 4.0 / 6.0, 3.0 / 6.0, 2.0 / 6.0, 1.0 / 6.0, 0.0],
    };

    pub fn named(name: &str) -> Result<Pattern, PatternError> {
        match name {
            "tripod" => Ok(Self::TRIPOD),
            "ripple" => Ok(Self::RIPPLE),
            "wave" => Ok(Self::WAVE),
            other => Err(PatternError::Unknown(other.to_owned())),
        }
    }

    /// Check ranges, and that no more than three legs are ever in the air.
    pub fn validate(&self) -> Result<(), PatternError> {
        if !(self.duty > 0.0 && self.duty < 1.0) {
            return Err(PatternError::Duty(self.duty));
        }
        for (leg, &value) in LegId::ALL.iter().zip(&self.swing_start) {
            if !(0.0..1.0).contains(&value) {
                return Err(PatternError::SwingStart { leg: *leg, value });
            }
        }
        // The set of legs in the air changes only at swing starts and ends: check just after
        // each of them.
        for k in 0..6 {
            for edge in [self.swing_start[k], self.swing_start[k] + 1.0 - self.duty] {
                let phase = fraction(edge + 1e-9);
                let count = (0..6).filter(|&i| self.in_swing(i, phase)).count();
                if count > 3 {
                    return Err(PatternError::TooManyInAir { count, phase });
                }
            }
        }
        Ok(())
    }

    /// The leg's phase in its own step cycle at cycle phase `t` ∈ [0, 1): 0 = touch-down,
    /// `duty` = lift-off.
    pub fn leg_phase(&self, leg: usize, t: f64) -> f64 {
        fraction(t - self.swing_start[leg] + self.duty)
    }

    pub fn in_swing(&self, leg: usize, t: f64) -> bool {
        self.leg_phase(leg, t) >= self.duty
    }
}

/// A phase wrapped to [0, 1): `x − ⌊x⌋`, which is `x.rem_euclid(1.0)` to the bit (both are
/// exact; only the sign of a zero may differ) without the software `fmod` that `rem_euclid` calls.
pub(crate) fn fraction(x: f64) -> f64 {
    x - floor(x)
}

/// `x.floor()` to the bit but for the sign of a zero, by the hardware's truncating conversion:
/// x86-64's baseline instruction set has no rounding instruction (SSE4.1's `roundsd`), so
/// `f64::floor` is a call into software. Below 2⁵² in magnitude truncation is exact, and a
/// negative non-integer steps down by one; at or above it every float is an integer already.
pub(crate) fn floor(x: f64) -> f64 {
    if x.abs() < 4_503_599_627_370_496.0 {
        let t = x as i64 as f64;
        if t > x { t - 1.0 } else { t }
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// `fraction` is the standard library's Euclidean remainder by one, bit for bit, over the
        /// phases a gait forms (a phase plus a tick, a phase less a swing start plus the duty).
        #[test]
        fn fraction_is_the_euclidean_remainder(x in -2.0f64..3.0) {
            prop_assert_eq!(fraction(x).to_bits(), x.rem_euclid(1.0).to_bits());
        }

        /// `floor` is the standard library's, over every magnitude (the exponent drawn
        /// uniformly, so integers, 2⁵² and beyond, and tiny values all occur) and both signs.
        #[test]
        fn floor_is_the_standard_floor(m in 1.0f64..2.0, e in -60i32..70, negative: bool) {
            let x = if negative { -m } else { m } * 2f64.powi(e);
            prop_assert_eq!(floor(x), x.floor());
            prop_assert_eq!(floor(x.trunc()), x.trunc().floor());
        }
    }

    /// The edges: zeros (whose sign may differ), the integers about 2⁵², infinities, NaN.
    #[test]
    fn floor_at_the_edges() {
        let big = 4_503_599_627_370_496.0_f64;
        for x in [
            0.5,
            -0.5,
            1.0,
            -1.0,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            big - 0.5,
            -(big - 0.5),
            big,
            -big,
            big + 1.0,
            -(big + 1.0),
            f64::MAX,
            f64::MIN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ] {
            assert_eq!(floor(x).to_bits(), x.floor().to_bits(), "{x}");
        }
        assert_eq!(floor(0.0), 0.0);
        assert_eq!(floor(-0.0), 0.0);
        assert!(floor(f64::NAN).is_nan());
    }
}
