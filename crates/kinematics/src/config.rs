//! The robot description file (TOML) and its validation.
//!
//! [`RobotConfig`] mirrors the file one to one; [`Robot::from_config`](crate::Robot::from_config)
//! validates it and builds the model. The seed's robot is embedded as [`DEFAULT_ROBOT_TOML`].

use std::f64::consts::PI;
use std::path::Path;

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::LegId;
use crate::model::{LegModel, Link, MassProperties, Robot};

/// The seed's robot (`config/robot.toml`), embedded so that no file is needed.
pub const DEFAULT_ROBOT_TOML: &str = include_str!("../../../config/robot.toml");

/// Name used in error messages for the embedded default.
pub const DEFAULT_ROBOT_NAME: &str = "<embedded config/robot.toml>";

/// The whole robot description file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    pub name: String,
    /// Height of the body origin above the floor when standing, m.
    pub standing_height_m: f64,
    pub body: BodyConfig,
    /// Leg kinematics and mass properties by type name (e.g. "corner", "middle").
    pub leg_types: std::collections::BTreeMap<String, LegTypeConfig>,
    /// Exactly the six legs L1…R3, each once.
    pub legs: Vec<LegConfig>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyConfig {
    pub mass_kg: f64,
    /// Centre of mass in the body frame, m.
    pub com_m: [f64; 3],
    /// Inertia about the centre of mass, body axes, kg·m².
    pub inertia_kg_m2: [[f64; 3]; 3],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegTypeConfig {
    /// Position of the foot on the tibia frame's x axis, m (§5.2.4).
    pub foot_offset_m: f64,
    pub coxa: LinkConfig,
    pub femur: LinkConfig,
    pub tibia: LinkConfig,
}

/// One link: its Craig modified-DH row (`α_{i-1}, a_{i-1}, d_i`, joint offset), the joint's
/// limits and the link's mass properties in its own DH frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkConfig {
    pub alpha_rad: f64,
    pub a_m: f64,
    pub d_m: f64,
    /// Added to the joint angle to give the DH θ (the tibia's θ3 + 90°).
    pub theta_offset_rad: f64,
    /// `[min, max]` of the joint angle (before the offset), rad.
    pub limits_rad: [f64; 2],
    pub mass_kg: f64,
    pub com_m: [f64; 3],
    pub inertia_kg_m2: [[f64; 3]; 3],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegConfig {
    pub id: String,
    pub leg_type: String,
    /// Origin of the leg frame {0} in the body frame, m.
    pub mount_m: [f64; 3],
    /// Rotation of {0} about the body z axis, rad.
    pub mount_yaw_rad: f64,
    /// Normal foot position NP (x, y) in the body frame, m (§17.1).
    pub normal_foot_m: [f64; 2],
}

/// Why a robot description could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{file}: cannot read")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    /// Syntax errors, missing keys, wrong types and unknown keys (the message names the key
    /// and its line).
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    /// A value that parsed but is not physically or kinematically acceptable.
    #[error("{file}: `{key}`: expected {expected}, found {found}")]
    Invalid {
        file: String,
        key: String,
        expected: String,
        found: String,
    },
}

impl RobotConfig {
    /// Parse a description; `file` names the source in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError::Parse {
            file: file.to_owned(),
            message: describe_toml_error(text, &e),
        })
    }

    /// The seed's robot.
    pub fn default_robot() -> Self {
        // The embedded file is checked by the test suite; failing here is a build defect.
        Self::parse(DEFAULT_ROBOT_TOML, DEFAULT_ROBOT_NAME)
            .unwrap_or_else(|e| panic!("embedded robot description is invalid: {e}"))
    }

    /// Serialize back to TOML (round-trips through [`RobotConfig::parse`]).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
}

/// One line: where (line, column and the text there) and what, e.g.
/// "line 48, column 1 (`[leg_types.corner.femur]`): missing field `mass_kg`".
pub fn describe_toml_error(text: &str, e: &toml::de::Error) -> String {
    let what = e.message().trim_end().replace('\n', " ");
    match e.span() {
        Some(span) => {
            let start = span.start.min(text.len());
            let before = &text.as_bytes()[..start];
            let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
            let line_start = before
                .iter()
                .rposition(|&b| b == b'\n')
                .map_or(0, |i| i + 1);
            let column = text[line_start..start].chars().count() + 1;
            let snippet = text[line_start..].lines().next().unwrap_or("").trim();
            format!("line {line}, column {column} (`{snippet}`): {what}")
        }
        None => what,
    }
}

/// Read and validate a robot description file.
pub fn load_robot(path: &Path) -> Result<Robot, ConfigError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        file: file.clone(),
        source,
    })?;
    Robot::from_config(&RobotConfig::parse(&text, &file)?, &file)
}

/// Validation helpers. Each check names the key path it concerns.
pub(crate) struct Validator<'a> {
    pub file: &'a str,
}

impl Validator<'_> {
    pub fn invalid(&self, key: &str, expected: &str, found: impl ToString) -> ConfigError {
        ConfigError::Invalid {
            file: self.file.to_owned(),
            key: key.to_owned(),
            expected: expected.to_owned(),
            found: found.to_string(),
        }
    }

    pub fn finite(&self, key: &str, v: f64) -> Result<f64, ConfigError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.invalid(key, "a finite number", v))
        }
    }

    pub fn positive(&self, key: &str, v: f64, expected: &str) -> Result<f64, ConfigError> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.invalid(key, expected, v))
        }
    }

    pub fn vector(&self, key: &str, v: [f64; 3]) -> Result<Vector3<f64>, ConfigError> {
        for (i, x) in v.iter().enumerate() {
            self.finite(&format!("{key}[{i}]"), *x)?;
        }
        Ok(Vector3::from(v))
    }

    /// Symmetric and positive definite, as an inertia about the centre of mass must be; also
    /// the triangle inequality of principal moments (a physical body satisfies it).
    pub fn inertia(&self, key: &str, rows: [[f64; 3]; 3]) -> Result<Matrix3<f64>, ConfigError> {
        let m = Matrix3::from_fn(|r, c| rows[r][c]);
        if m.iter().any(|x| !x.is_finite()) {
            return Err(self.invalid(key, "finite entries", format!("{rows:?}")));
        }
        let scale = m.abs().max().max(f64::MIN_POSITIVE);
        for (r, c) in [(0, 1), (0, 2), (1, 2)] {
            if (m[(r, c)] - m[(c, r)]).abs() > 1e-9 * scale {
                return Err(self.invalid(
                    &format!("{key}[{r}][{c}]"),
                    &format!(
                        "a symmetric inertia matrix (equal to [{c}][{r}] = {})",
                        m[(c, r)]
                    ),
                    m[(r, c)],
                ));
            }
        }
        if m.cholesky().is_none() {
            return Err(self.invalid(
                key,
                "a positive-definite inertia matrix",
                format!("{rows:?}"),
            ));
        }
        let e = m.symmetric_eigenvalues();
        let (a, b, c) = (e[0], e[1], e[2]);
        let tol = 1e-9 * scale;
        if a + b < c - tol || a + c < b - tol || b + c < a - tol {
            return Err(self.invalid(
                key,
                "principal moments satisfying the triangle inequality",
                format!("{e:?}"),
            ));
        }
        Ok(m)
    }

    pub fn mass_properties(
        &self,
        key: &str,
        mass_kg: f64,
        com_m: [f64; 3],
        inertia: [[f64; 3]; 3],
    ) -> Result<MassProperties, ConfigError> {
        Ok(MassProperties {
            mass: self.positive(&format!("{key}.mass_kg"), mass_kg, "a positive mass in kg")?,
            com: self.vector(&format!("{key}.com_m"), com_m)?,
            inertia: self.inertia(&format!("{key}.inertia_kg_m2"), inertia)?,
        })
    }

    pub fn link(&self, key: &str, l: &LinkConfig) -> Result<Link, ConfigError> {
        let alpha = self.finite(&format!("{key}.alpha_rad"), l.alpha_rad)?;
        let a = self.finite(&format!("{key}.a_m"), l.a_m)?;
        if a < 0.0 {
            return Err(self.invalid(&format!("{key}.a_m"), "a length ≥ 0 m", a));
        }
        let d = self.finite(&format!("{key}.d_m"), l.d_m)?;
        let theta_offset = self.finite(&format!("{key}.theta_offset_rad"), l.theta_offset_rad)?;
        let [lo, hi] = l.limits_rad;
        let lkey = format!("{key}.limits_rad");
        if !(lo.is_finite() && hi.is_finite() && -PI <= lo && lo < hi && hi <= PI) {
            return Err(self.invalid(
                &lkey,
                "[min, max] with -π ≤ min < max ≤ π rad",
                format!("[{lo}, {hi}]"),
            ));
        }
        Ok(Link {
            alpha,
            a,
            d,
            theta_offset,
            limits: (lo, hi),
            mass: self.mass_properties(key, l.mass_kg, l.com_m, l.inertia_kg_m2)?,
        })
    }
}

/// Structural checks that the closed-form inverse kinematics relies on (§6): a vertical coxa
/// axis through the mount, a femur axis perpendicular to it, a tibia axis parallel to the femur's.
pub(crate) fn check_leg_structure(
    v: &Validator<'_>,
    key: &str,
    links: &[Link; 3],
) -> Result<(), ConfigError> {
    let close = |x: f64, y: f64| (x - y).abs() < 1e-9;
    if !close(links[0].alpha, 0.0) {
        return Err(v.invalid(
            &format!("{key}.coxa.alpha_rad"),
            "0 (a vertical coxa axis; a servo mounted upside down is a servo direction, not α = π)",
            links[0].alpha,
        ));
    }
    if !close(links[0].a, 0.0) {
        return Err(v.invalid(
            &format!("{key}.coxa.a_m"),
            "0 (coxa axis through the mount)",
            links[0].a,
        ));
    }
    if !close(links[1].alpha, PI / 2.0) {
        return Err(v.invalid(&format!("{key}.femur.alpha_rad"), "π/2", links[1].alpha));
    }
    if !close(links[2].alpha.abs(), PI) {
        return Err(v.invalid(&format!("{key}.tibia.alpha_rad"), "π", links[2].alpha));
    }
    Ok(())
}

pub(crate) fn build_leg(
    v: &Validator<'_>,
    index: usize,
    cfg: &LegConfig,
    types: &std::collections::BTreeMap<String, LegTypeConfig>,
) -> Result<(LegId, LegModel, [f64; 2]), ConfigError> {
    let key = format!("legs[{index}]");
    let id: LegId = cfg.id.parse().map_err(|_| {
        v.invalid(
            &format!("{key}.id"),
            "one of L1, L2, L3, R1, R2, R3",
            &cfg.id,
        )
    })?;
    let ty = types.get(&cfg.leg_type).ok_or_else(|| {
        let known: Vec<&str> = types.keys().map(String::as_str).collect();
        v.invalid(
            &format!("{key}.leg_type"),
            &format!("one of the [leg_types] tables {known:?}"),
            &cfg.leg_type,
        )
    })?;
    let tkey = format!("leg_types.{}", cfg.leg_type);
    let links = [
        v.link(&format!("{tkey}.coxa"), &ty.coxa)?,
        v.link(&format!("{tkey}.femur"), &ty.femur)?,
        v.link(&format!("{tkey}.tibia"), &ty.tibia)?,
    ];
    check_leg_structure(v, &tkey, &links)?;
    let foot = v.positive(
        &format!("{tkey}.foot_offset_m"),
        ty.foot_offset_m,
        "a positive length in m",
    )?;
    let mount = v.vector(&format!("{key}.mount_m"), cfg.mount_m)?;
    let yaw = v.finite(&format!("{key}.mount_yaw_rad"), cfg.mount_yaw_rad)?;
    for (i, x) in cfg.normal_foot_m.iter().enumerate() {
        v.finite(&format!("{key}.normal_foot_m[{i}]"), *x)?;
    }
    Ok((
        id,
        LegModel::new(id, mount, yaw, links, foot),
        cfg.normal_foot_m,
    ))
}
