//! The simulator's two dynamic models behind one interface: the seed's own model
//! ([`ThesisModel`]) and the rapier3d rigid-body model ([`RapierModel`]).

use hexapod_kinematics::{JointAngles, Robot};

use crate::rapier::RapierModel;
use crate::thesis::{SimError, SimState, ThesisModel};

/// A dynamic model of the robot stepped at a fixed step with 18 joint targets.
pub trait Dynamics {
    /// Advance one step with the given joint targets (rad).
    fn step(&mut self, targets: &JointAngles) -> Result<&SimState, SimError>;
    fn state(&self) -> &SimState;
    /// The fixed step, s.
    fn dt_s(&self) -> f64;
    /// Height of the flat floor, m.
    fn floor_z_m(&self) -> f64;
    fn robot(&self) -> &Robot;

    /// Run with constant targets for `duration_s`.
    fn run_for(&mut self, targets: &JointAngles, duration_s: f64) -> Result<&SimState, SimError> {
        let n = (duration_s / self.dt_s()).round() as u64;
        for _ in 0..n {
            self.step(targets)?;
        }
        Ok(self.state())
    }
}

impl Dynamics for ThesisModel {
    fn step(&mut self, targets: &JointAngles) -> Result<&SimState, SimError> {
        ThesisModel::step(self, targets)
    }
    fn state(&self) -> &SimState {
        ThesisModel::state(self)
    }
    fn dt_s(&self) -> f64 {
        self.params().dt_s
    }
    fn floor_z_m(&self) -> f64 {
        self.params().floor_z_m
    }
    fn robot(&self) -> &Robot {
        ThesisModel::robot(self)
    }
}

impl Dynamics for RapierModel {
    fn step(&mut self, targets: &JointAngles) -> Result<&SimState, SimError> {
        RapierModel::step(self, targets)
    }
    fn state(&self) -> &SimState {
        RapierModel::state(self)
    }
    fn dt_s(&self) -> f64 {
        self.params().dt_s
    }
    fn floor_z_m(&self) -> f64 {
        self.params().floor_z_m
    }
    fn robot(&self) -> &Robot {
        RapierModel::robot(self)
    }
}

/// Which model to run (`--model` on the command line).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// The seed's model (ch. 7–8).
    #[default]
    Thesis,
    /// The rapier3d rigid-body model.
    Rapier,
}

/// Either model, chosen at run time.
#[derive(Debug)]
pub enum AnyModel {
    Thesis(Box<ThesisModel>),
    Rapier(Box<RapierModel>),
}

impl AnyModel {
    pub fn kind(&self) -> ModelKind {
        match self {
            AnyModel::Thesis(_) => ModelKind::Thesis,
            AnyModel::Rapier(_) => ModelKind::Rapier,
        }
    }
}

impl Dynamics for AnyModel {
    fn step(&mut self, targets: &JointAngles) -> Result<&SimState, SimError> {
        match self {
            AnyModel::Thesis(m) => ThesisModel::step(m, targets),
            AnyModel::Rapier(m) => RapierModel::step(m, targets),
        }
    }
    fn state(&self) -> &SimState {
        match self {
            AnyModel::Thesis(m) => m.state(),
            AnyModel::Rapier(m) => m.state(),
        }
    }
    fn dt_s(&self) -> f64 {
        match self {
            AnyModel::Thesis(m) => m.params().dt_s,
            AnyModel::Rapier(m) => m.params().dt_s,
        }
    }
    fn floor_z_m(&self) -> f64 {
        match self {
            AnyModel::Thesis(m) => m.params().floor_z_m,
            AnyModel::Rapier(m) => m.params().floor_z_m,
        }
    }
    fn robot(&self) -> &Robot {
        match self {
            AnyModel::Thesis(m) => m.robot(),
            AnyModel::Rapier(m) => m.robot(),
        }
    }
}
