//! Servo calibration: which SSC-32 channel drives each joint, which way it turns, its centre
//! pulse, its µs per radian and its pulse limits. Configuration, not code
//! (`config/servos.toml`, embedded as the default).

use std::collections::BTreeMap;

use hexapod_kinematics::{JointAngles, LegId};
use serde::{Deserialize, Serialize};

use crate::protocol::{BOARD_MAX_US, BOARD_MIN_US, CHANNELS};

/// The built-in calibration.
pub const DEFAULT_SERVOS_TOML: &str = include_str!("../../../config/servos.toml");

/// One leg's three servos (coxa, femur, tibia).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegServos {
    pub channels: [u8; 3],
    /// +1: a positive joint angle is a longer pulse; −1: shorter.
    pub direction: [i8; 3],
    /// Pulse at joint angle 0, µs.
    pub center_us: [f64; 3],
    /// Pulse change per radian, µs.
    pub us_per_rad: [f64; 3],
    pub min_us: [u16; 3],
    pub max_us: [u16; 3],
}

/// The serial link settings and all 18 servos.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoConfig {
    /// 9600, 38400 or 115200.
    pub baud: u32,
    /// Servo frame rate, Hz (the servos' own PWM rate is 50 Hz).
    pub frame_rate_hz: f64,
    /// Group move time sent with each frame, ms: the board interpolates to the new pulses over
    /// it (a frame period smooths motion between frames). Absent: move at once.
    pub move_time_ms: Option<u16>,
    /// Per leg, by name (L1 … R3).
    pub legs: BTreeMap<String, LegServos>,
}

/// Configuration errors, naming the file, the key and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ServoConfigError {
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    #[error("{file}: `{key}`: expected {expected}, found {found}")]
    Invalid {
        file: String,
        key: String,
        expected: String,
        found: String,
    },
}

/// A pulse the calibration produced, and whether the joint target had to be clamped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pulse {
    pub channel: u8,
    pub us: u16,
    pub clamped: bool,
}

/// A validated calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct Servos {
    pub config: ServoConfig,
    legs: [LegServos; 6],
}

impl ServoConfig {
    pub fn parse(text: &str, file: &str) -> Result<Servos, ServoConfigError> {
        let cfg: ServoConfig = toml::from_str(text).map_err(|e| ServoConfigError::Parse {
            file: file.to_owned(),
            message: hexapod_kinematics::config::describe_toml_error(text, &e),
        })?;
        Servos::new(cfg, file)
    }
}

impl Servos {
    /// The built-in calibration.
    pub fn default_servos() -> Servos {
        ServoConfig::parse(DEFAULT_SERVOS_TOML, "config/servos.toml")
            .expect("the built-in servo calibration is valid")
    }

    /// Validate a configuration; `file` names it in errors.
    pub fn new(config: ServoConfig, file: &str) -> Result<Servos, ServoConfigError> {
        let invalid = |key: String, expected: &str, found: String| ServoConfigError::Invalid {
            file: file.to_owned(),
            key,
            expected: expected.to_owned(),
            found,
        };
        if ![9600, 38400, 115200].contains(&config.baud) {
            return Err(invalid(
                "baud".into(),
                "9600, 38400 or 115200",
                config.baud.to_string(),
            ));
        }
        if !(config.frame_rate_hz.is_finite() && config.frame_rate_hz > 0.0) {
            return Err(invalid(
                "frame_rate_hz".into(),
                "a rate > 0 Hz",
                config.frame_rate_hz.to_string(),
            ));
        }
        for name in config.legs.keys() {
            if name.parse::<LegId>().is_err() {
                return Err(invalid(
                    format!("legs.{name}"),
                    "a leg name L1, L2, L3, R1, R2 or R3",
                    name.clone(),
                ));
            }
        }
        let mut used: [Option<String>; CHANNELS] = std::array::from_fn(|_| None);
        let mut legs = Vec::with_capacity(6);
        for leg in LegId::ALL {
            let name = leg.name();
            let Some(l) = config.legs.get(name) else {
                return Err(invalid(
                    format!("legs.{name}"),
                    "the leg's servo table",
                    "nothing".into(),
                ));
            };
            for j in 0..3 {
                let key = |field: &str| format!("legs.{name}.{field}[{j}]");
                let ch = l.channels[j];
                if ch as usize >= CHANNELS {
                    return Err(invalid(key("channels"), "a channel 0–31", ch.to_string()));
                }
                if let Some(other) = &used[ch as usize] {
                    return Err(invalid(
                        key("channels"),
                        "a channel no other servo uses",
                        format!("{ch}, already used by {other}"),
                    ));
                }
                used[ch as usize] = Some(key("channels"));
                if l.direction[j] != 1 && l.direction[j] != -1 {
                    return Err(invalid(
                        key("direction"),
                        "1 or -1",
                        l.direction[j].to_string(),
                    ));
                }
                let (lo, hi) = (l.min_us[j], l.max_us[j]);
                if lo < BOARD_MIN_US || hi > BOARD_MAX_US || lo >= hi {
                    return Err(invalid(
                        key("min_us/max_us"),
                        "500 ≤ min_us < max_us ≤ 2500",
                        format!("{lo}–{hi}"),
                    ));
                }
                let c = l.center_us[j];
                if !(c.is_finite() && c >= lo as f64 && c <= hi as f64) {
                    return Err(invalid(
                        key("center_us"),
                        "a centre pulse within the limits",
                        c.to_string(),
                    ));
                }
                let k = l.us_per_rad[j];
                if !(k.is_finite() && k > 0.0) {
                    return Err(invalid(key("us_per_rad"), "a value > 0", k.to_string()));
                }
            }
            legs.push(l.clone());
        }
        let legs: [LegServos; 6] = legs
            .try_into()
            .map_err(|_| invalid("legs".into(), "six legs", "fewer".into()))?;
        Ok(Servos { config, legs })
    }

    pub fn leg(&self, leg: LegId) -> &LegServos {
        &self.legs[leg.index()]
    }

    /// The pulse for one joint angle (rad), clamped to the servo's limits.
    pub fn pulse(&self, leg: LegId, joint: usize, angle: f64) -> Pulse {
        let l = &self.legs[leg.index()];
        let raw = l.center_us[joint] + l.direction[joint] as f64 * l.us_per_rad[joint] * angle;
        let (lo, hi) = (l.min_us[joint] as f64, l.max_us[joint] as f64);
        let clamped = !(raw >= lo && raw <= hi);
        let us = if raw.is_nan() {
            l.center_us[joint]
        } else {
            raw.clamp(lo, hi)
        };
        Pulse {
            channel: l.channels[joint],
            us: us.round() as u16,
            clamped,
        }
    }

    /// All 18 pulses for a set of joint targets, in leg order; returns how many were clamped.
    pub fn pulses(&self, q: &JointAngles, out: &mut [(u8, u16); 18]) -> usize {
        let mut clamped = 0;
        for leg in LegId::ALL {
            for j in 0..3 {
                let p = self.pulse(leg, j, q[leg.index()][j]);
                out[3 * leg.index() + j] = (p.channel, p.us);
                clamped += p.clamped as usize;
            }
        }
        clamped
    }

    /// The joint angle a pulse means (inverse of [`Servos::pulse`] inside the limits).
    pub fn angle(&self, leg: LegId, joint: usize, us: u16) -> f64 {
        let l = &self.legs[leg.index()];
        (us as f64 - l.center_us[joint]) / (l.direction[joint] as f64 * l.us_per_rad[joint])
    }

    /// The 18 channels in leg order.
    pub fn channels(&self) -> [u8; 18] {
        std::array::from_fn(|i| self.legs[i / 3].channels[i % 3])
    }

    /// Serialize back to TOML (for `hexapodd calibrate`).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(&self.config).unwrap_or_default()
    }
}
