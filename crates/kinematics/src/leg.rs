//! Leg and joint identifiers and the joint-space value types shared by every crate.

use std::fmt;
use std::str::FromStr;

/// One of the six legs, named as in the seed (§4.2.1): L = left, R = right; 1 front, 2 middle,
/// 3 rear.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub enum LegId {
    L1,
    L2,
    L3,
    R1,
    R2,
    R3,
}

impl LegId {
    /// All legs in the order used by every per-leg array of this project.
    pub const ALL: [LegId; 6] = [
        LegId::L1,
        LegId::L2,
        LegId::L3,
        LegId::R1,
        LegId::R2,
        LegId::R3,
    ];

    /// Index of this leg in per-leg arrays (`LegId::ALL[leg.index()] == leg`).
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The leg's name as the seed writes it ("L1" …).
    pub const fn name(self) -> &'static str {
        match self {
            LegId::L1 => "L1",
            LegId::L2 => "L2",
            LegId::L3 => "L3",
            LegId::R1 => "R1",
            LegId::R2 => "R2",
            LegId::R3 => "R3",
        }
    }

    /// `true` for the two middle legs, whose kinematics (Table 5.3) differ from the others'.
    pub const fn is_middle(self) -> bool {
        matches!(self, LegId::L2 | LegId::R2)
    }
}

impl fmt::Display for LegId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Error of parsing a leg name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown leg {0:?}: expected one of L1, L2, L3, R1, R2, R3")]
pub struct UnknownLeg(pub String);

impl FromStr for LegId {
    type Err = UnknownLeg;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        LegId::ALL
            .into_iter()
            .find(|l| l.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| UnknownLeg(s.to_owned()))
    }
}

/// One of a leg's three joints (§5.1): the coxa turns about a vertical axis and swings the leg
/// fore and aft, the femur lifts it, the tibia is the knee.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Joint {
    Coxa,
    Femur,
    Tibia,
}

impl Joint {
    pub const ALL: [Joint; 3] = [Joint::Coxa, Joint::Femur, Joint::Tibia];

    pub const fn index(self) -> usize {
        self as usize
    }

    pub const fn name(self) -> &'static str {
        match self {
            Joint::Coxa => "coxa",
            Joint::Femur => "femur",
            Joint::Tibia => "tibia",
        }
    }
}

impl fmt::Display for Joint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The three joint angles of one leg `[θ1 coxa, θ2 femur, θ3 tibia]`, in radians, as the seed
/// defines them (the tibia's DH angle is θ3 + 90°, Table 5.2).
pub type LegAngles = [f64; 3];

/// The 18 joint angles of the robot, indexed by [`LegId::index`] then [`Joint::index`].
pub type JointAngles = [LegAngles; 6];
