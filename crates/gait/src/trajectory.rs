//! The foot trajectory (§19): straight in x-y between the extreme positions, and a swing height
//! profile through N knots, interpolated so that it starts and ends on the ground with zero
//! vertical velocity.

use serde::{Deserialize, Serialize};

/// The swing's height above the ground at N evenly spaced interior points of the swing
/// (swing phase k/(N+1), k = 1…N), m. The ends are on the ground with zero vertical velocity; in
/// between, a monotone cubic (Fritsch–Carlson) that never overshoots the knots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwingProfile {
    pub heights: Vec<f64>,
}

impl Default for SwingProfile {
    /// The seed's optimized profile (§19: z = [−0.1402, −0.1112, −0.1161, −0.1258, −0.1301] m in
    /// the body frame at the 0.15 m standing height), as heights above the ground.
    fn default() -> Self {
        Self {
            heights: vec![0.0098, 0.0388, 0.0339, 0.0242, 0.0199],
        }
    }
}

/// Profile errors.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProfileError {
    #[error("the swing profile needs at least one knot")]
    Empty,
    #[error(
        "swing height {index} must be finite and ≥ 0 m (the foot cannot go below the ground), found {value}"
    )]
    Height { index: usize, value: f64 },
}

impl SwingProfile {
    /// The seed's initial guess (§19): a square wave, 0.02 m up for the whole swing.
    pub fn square(n: usize, height: f64) -> Self {
        Self {
            heights: vec![height; n],
        }
    }

    pub fn validate(&self) -> Result<(), ProfileError> {
        if self.heights.is_empty() {
            return Err(ProfileError::Empty);
        }
        for (index, &value) in self.heights.iter().enumerate() {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ProfileError::Height { index, value });
            }
        }
        Ok(())
    }

    /// Height above the ground at swing phase `s` ∈ [0, 1].
    pub fn height(&self, s: f64) -> f64 {
        self.height_with(s, |k| self.tangent(k))
    }

    /// Knot k's value: k = 0…n+1 at s = k h, with y₀ = y_{n+1} = 0.
    fn knot(&self, k: usize) -> f64 {
        if k == 0 || k > self.heights.len() {
            0.0
        } else {
            self.heights[k - 1]
        }
    }

    /// Knot k's Hermite tangent (slope × knot spacing h). Fritsch–Carlson: zero at the ends
    /// (zero vertical velocity on the ground) and at local extrema, else the harmonic mean of
    /// the neighbouring secants.
    fn tangent(&self, k: usize) -> f64 {
        let n = self.heights.len();
        let h = 1.0 / (n + 1) as f64;
        if k == 0 || k == n + 1 {
            return 0.0;
        }
        let y = |k| self.knot(k);
        let (d0, d1) = ((y(k) - y(k - 1)) / h, (y(k + 1) - y(k)) / h);
        let slope = if d0 * d1 <= 0.0 {
            0.0
        } else {
            2.0 / (1.0 / d0 + 1.0 / d1)
        };
        slope * h
    }

    /// The monotone cubic through the knots at `s`, with knot k's tangent `tangent(k)`.
    #[inline]
    fn height_with(&self, s: f64, tangent: impl Fn(usize) -> f64) -> f64 {
        let n = self.heights.len();
        if n == 0 {
            return 0.0;
        }
        // In knot spacings (the knots are h = 1/(n + 1) apart): no division.
        let u = s.clamp(0.0, 1.0) * (n + 1) as f64;
        // u ≥ 0 here, so truncation is the floor (without the software `floor` call).
        let k = (u as usize).min(n);
        let t = u - k as f64;
        let (y0, y1, m0, m1) = (self.knot(k), self.knot(k + 1), tangent(k), tangent(k + 1));
        let (t2, t3) = (t * t, t * t * t);
        (2.0 * t3 - 3.0 * t2 + 1.0) * y0
            + (t3 - 2.0 * t2 + t) * m0
            + (-2.0 * t3 + 3.0 * t2) * y1
            + (t3 - t2) * m1
    }
}

/// A swing profile with its knots' tangents worked out once, for the generator to evaluate
/// every tick: the same heights as [`SwingProfile::height`], bit for bit.
#[derive(Debug, Clone, PartialEq)]
pub struct SwingCurve {
    profile: SwingProfile,
    tangents: Vec<f64>,
}

impl SwingCurve {
    pub fn new(profile: SwingProfile) -> Self {
        let tangents = (0..profile.heights.len() + 2)
            .map(|k| profile.tangent(k))
            .collect();
        Self { profile, tangents }
    }

    pub fn profile(&self) -> &SwingProfile {
        &self.profile
    }

    /// Height above the ground at swing phase `s` ∈ [0, 1].
    #[inline]
    pub fn height(&self, s: f64) -> f64 {
        self.profile.height_with(s, |k| self.tangents[k])
    }
}

/// Smoothstep 3s² − 2s³: from 0 to 1 with zero velocity at both ends (the x-y progress of a
/// swing along its straight line).
pub fn smoothstep(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}

/// Cubic Hermite on s ∈ [0, 1] from `a` to `b` with end tangents `ma`, `mb` (per unit s).
pub fn hermite(
    s: f64,
    a: hexapod_kinematics::nalgebra::Vector2<f64>,
    b: hexapod_kinematics::nalgebra::Vector2<f64>,
    ma: hexapod_kinematics::nalgebra::Vector2<f64>,
    mb: hexapod_kinematics::nalgebra::Vector2<f64>,
) -> hexapod_kinematics::nalgebra::Vector2<f64> {
    let s = s.clamp(0.0, 1.0);
    let (s2, s3) = (s * s, s * s * s);
    a * (2.0 * s3 - 3.0 * s2 + 1.0)
        + ma * (s3 - 2.0 * s2 + s)
        + b * (-2.0 * s3 + 3.0 * s2)
        + mb * (s3 - s2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The curve's cached tangents give the profile's heights bit for bit.
        #[test]
        fn the_curve_is_the_profile(
            heights in prop::collection::vec(0.0f64..0.05, 1..8),
            s in prop::collection::vec(-0.1f64..1.1, 16),
        ) {
            let profile = SwingProfile { heights };
            let curve = SwingCurve::new(profile.clone());
            for s in s {
                prop_assert_eq!(curve.height(s).to_bits(), profile.height(s).to_bits());
            }
        }
    }
}
