//! The rapier3d rigid-body model: the same robot config as 19 rigid bodies (the body and 18
//! links, with the config's masses and inertias), 18 revolute joints with position motors
//! standing in for the servos, colliders for the feet, legs and body, and the course's terrain.
//!
//! # Servos
//! Each joint motor runs the seed's servo law (eqs. 7.1–7.10) as an acceleration-based
//! motor: `θ̈ = b (c (θ_ref − θ) − θ̇)` is rapier's `stiffness (θ_target − θ) + damping
//! (θ̇_target − θ̇)` with stiffness `b c`, damping `b` and `θ̇_target = 0`. When the velocity
//! reference `c (θ_ref − θ)` exceeds the load-dependent speed limit `ω_max(τ)`, the motor switches
//! to the clamped law `θ̈ = b (±ω_max − θ̇)` (stiffness 0, damping `b`, `θ̇_target = ±ω_max`),
//! exactly as the seed's model clamps its velocity reference. The load torque τ is the
//! Newton–Euler torque of the leg under the measured body motion and foot force (the load a
//! servo senses), low-passed as in the thesis model; the motor's torque is capped at the
//! servo's stall torque. So the step response is the seed's (a test holds the two models'
//! rise times within 10 %), while the legs' motion answers to the real contact forces.
//!
//! # Joints
//! [`JointKind::Impulse`] (the default) solves the joints as constraints among free bodies:
//! fast, and stable at the default 1 ms step with 4 substeps. [`JointKind::Multibody`] uses
//! reduced coordinates: exact joints, but rapier rebuilds and factorizes the mass matrix each
//! substep, several times slower on this robot (the benchmark reports both).
//!
//! # Contact
//! rapier's contacts are rigid with a regularized (soft) correction, not the thesis model's
//! spring–damper: a foot rests on the floor with a sinkage of a fraction of a millimetre
//! rather than the thesis model's weight share / k ≈ 0.18 mm, and friction is Coulomb (the
//! thesis model's stick–slip option, not its viscous default). The foot is a ball of
//! `foot_radius_m` centred on the model's foot point, so the body rests that much higher.

use nalgebra::{Matrix3, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3};
use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::prelude::{
    ColliderBuilder, ColliderHandle, GenericJoint, GenericJointBuilder, Group, ImpulseJointHandle,
    InteractionGroups, InteractionTestMode, JointAxesMask, JointAxis, MassProperties, MotorModel,
    MultibodyJointHandle, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle, RigidBodyType,
    SpringCoefficients,
};
use serde::{Deserialize, Serialize};

use hexapod_kinematics::{BodyPose, FrameMotion, JointAngles, LegId, LegMotion, Robot, Transform};
use hexapod_nav::TerrainConfig;

use crate::servo::{ServoParams, ServoState};
use crate::thesis::{SimError, SimState};

/// How the legs' joints are solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// Constraints between free bodies: twice as fast, but the chains do not converge.
    Impulse,
    /// Reduced coordinates: exact joints.
    #[default]
    Multibody,
}

/// Parameters of the rapier model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RapierParams {
    /// Fixed step, s.
    pub dt_s: f64,
    /// Solver substeps per step.
    pub substeps: usize,
    /// Constraint-solver iterations per substep.
    pub iterations: usize,
    pub joints: JointKind,
    pub gravity_m_s2: f64,
    /// Height of the floor, m.
    pub floor_z_m: f64,
    pub servo: ServoParams,
    /// Largest torque a servo gives, N·m (HS-645MG: 0.94 N·m at 6 V).
    pub stall_torque_n_m: f64,
    /// Coulomb friction coefficient of the feet and legs on the floor.
    pub friction_coefficient: f64,
    /// Radius of the ball at each foot point, m.
    pub foot_radius_m: f64,
    /// Stiffness of a servo about its reference angle, N·m/rad.
    pub motor_stiffness_n_m_rad: f64,
    /// Damping of a servo about its reference speed, N·m·s/rad.
    pub motor_damping_n_m_s: f64,
    /// Natural frequency of the contacts' error correction, Hz.
    pub contact_frequency_hz: f64,
    /// Damping ratio of the contacts' error correction.
    pub contact_damping_ratio: f64,
}

impl Default for RapierParams {
    fn default() -> Self {
        Self {
            dt_s: 0.001,
            substeps: 1,
            iterations: 1,
            joints: JointKind::Multibody,
            gravity_m_s2: hexapod_kinematics::GRAVITY,
            floor_z_m: 0.0,
            servo: ServoParams::default(),
            stall_torque_n_m: hexapod_kinematics::urdf::SERVO_EFFORT_N_M,
            friction_coefficient: 0.6,
            foot_radius_m: hexapod_kinematics::urdf::FOOT_RADIUS_M,
            motor_stiffness_n_m_rad: 50.0,
            motor_damping_n_m_s: 0.4,
            contact_frequency_hz: 30.0,
            contact_damping_ratio: 5.0,
        }
    }
}

impl RapierParams {
    /// Check the parameters: positive values, a stable servo law at the substep.
    pub fn validate(&self) -> Result<(), SimError> {
        let positive = |key: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(SimError::InvalidParameter {
                    key,
                    expected: "a positive number".into(),
                    found: v.to_string(),
                })
            }
        };
        positive("dt_s", self.dt_s)?;
        positive("servo.b", self.servo.b)?;
        positive("servo.c", self.servo.c)?;
        positive("servo.speed_limit_rad_s", self.servo.speed_limit_rad_s)?;
        positive("stall_torque_n_m", self.stall_torque_n_m)?;
        positive("friction_coefficient", self.friction_coefficient)?;
        positive("foot_radius_m", self.foot_radius_m)?;
        positive("motor_stiffness_n_m_rad", self.motor_stiffness_n_m_rad)?;
        positive("motor_damping_n_m_s", self.motor_damping_n_m_s)?;
        positive("contact_frequency_hz", self.contact_frequency_hz)?;
        positive("contact_damping_ratio", self.contact_damping_ratio)?;
        if !(1..=64).contains(&self.iterations) {
            return Err(SimError::InvalidParameter {
                key: "iterations",
                expected: "1 to 64".into(),
                found: self.iterations.to_string(),
            });
        }
        if !(1..=64).contains(&self.substeps) {
            return Err(SimError::InvalidParameter {
                key: "substeps",
                expected: "1 to 64".into(),
                found: self.substeps.to_string(),
            });
        }
        if !(self.gravity_m_s2.is_finite() && self.gravity_m_s2 >= 0.0) {
            return Err(SimError::InvalidParameter {
                key: "gravity_m_s2",
                expected: "a non-negative number".into(),
                found: self.gravity_m_s2.to_string(),
            });
        }
        if self.dt_s > 0.01 {
            return Err(SimError::Unstable {
                dt_s: self.dt_s,
                reason: "the servo loop (b = 217 /s) needs a step of 10 ms or less".into(),
            });
        }
        Ok(())
    }
}

/// Collision groups: the robot's parts touch the terrain, never each other.
const ROBOT: Group = Group::GROUP_1;
const TERRAIN: Group = Group::GROUP_2;

fn robot_groups() -> InteractionGroups {
    InteractionGroups::new(ROBOT, TERRAIN, InteractionTestMode::And)
}

fn terrain_groups() -> InteractionGroups {
    InteractionGroups::new(TERRAIN, ROBOT, InteractionTestMode::And)
}

fn to_vec(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

fn from_vec(v: Vector) -> Vector3<f64> {
    Vector3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

fn to_pose(iso: &Transform) -> Pose {
    let q = UnitQuaternion::from_rotation_matrix(&iso.rotation);
    Pose::from_parts(
        to_vec(&iso.translation.vector),
        Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

fn from_rot(r: &Rotation) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(
        f64::from(r.w),
        f64::from(r.x),
        f64::from(r.y),
        f64::from(r.z),
    ))
}

/// The joint frame whose x axis (rapier's revolute axis) is a DH frame's z axis.
fn x_to_z() -> Transform {
    Transform::from_parts(
        Translation3::identity(),
        Rotation3::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2),
    )
}

#[derive(Debug, Clone, Copy)]
enum JointHandle {
    Impulse(ImpulseJointHandle),
    Multibody(MultibodyJointHandle),
}

/// One joint: its handle and the DH frame it turns, seen from the parent body at zero angle.
#[derive(Debug, Clone, Copy)]
struct Joint {
    handle: JointHandle,
    parent: RigidBodyHandle,
    child: RigidBodyHandle,
    /// Parent body ← the DH frame at zero joint angle (the child body's frame is the DH frame).
    zero: Transform,
    /// The motor as last written: (target angle, target speed, stiffness), to write only on
    /// change.
    motor: (f32, f32, f32),
}

/// The robot and its world in rapier3d.
pub struct RapierModel {
    robot: Robot,
    params: RapierParams,
    world: PhysicsWorld,
    body: RigidBodyHandle,
    links: [[RigidBodyHandle; 3]; 6],
    joints: [[Joint; 3]; 6],
    feet: [ColliderHandle; 6],
    servos: [[ServoState; 3]; 6],
    torques: JointAngles,
    /// Velocities of the last step, for accelerations by finite difference: joint rates, the
    /// body origin's velocity (world) and angular velocity (world).
    last_qd: JointAngles,
    last_v: Vector3<f64>,
    last_w: Vector3<f64>,
    state: SimState,
}

impl std::fmt::Debug for RapierModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RapierModel")
            .field("params", &self.params)
            .field("state", &self.state)
            .finish_non_exhaustive()
    }
}

impl RapierModel {
    /// The robot at `pose` with the given joint angles, at rest, on `terrain`.
    pub fn new(
        robot: Robot,
        params: RapierParams,
        terrain: &[TerrainConfig],
        pose: BodyPose,
        joints: JointAngles,
    ) -> Result<Self, SimError> {
        params.validate()?;
        for l in LegId::ALL {
            if joints[l.index()].iter().any(|a| !a.is_finite()) {
                return Err(SimError::InvalidTarget { leg: l });
            }
        }
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -params.gravity_m_s2 as f32);
        let ip = &mut world.integration_parameters;
        ip.dt = params.dt_s as f32;
        ip.num_solver_iterations = params.substeps;
        ip.num_internal_pgs_iterations = params.iterations;
        // Lengths are tenths of a metre: the allowed penetration and prediction distance scale.
        ip.length_unit = 0.1;
        let soft = SpringCoefficients::new(
            params.contact_frequency_hz as f32,
            params.contact_damping_ratio as f32,
        );
        ip.contact_softness = soft;
        ip.friction_model = rapier3d::prelude::FrictionModel::Coulomb;
        ip.static_contact_softness = soft;

        crate::terrain::build(
            terrain,
            params.floor_z_m,
            params.friction_coefficient,
            terrain_groups(),
            &mut world.colliders,
        );

        let body_pose = pose.transform();
        let b = &robot.body;
        let body = world.bodies.insert(rigid_part(&body_pose, b));
        // The body plate: a box over the leg mounts.
        let (hx, hy) = robot.body_half_extent();
        world.colliders.insert_with_parent(
            robot_part(ColliderBuilder::cuboid(hx as f32, hy as f32, 0.02), &params),
            body,
            &mut world.bodies,
        );

        let mut links = [[body; 3]; 6];
        let mut feet = [ColliderHandle::invalid(); 6];
        let mut joint_list: Vec<Joint> = Vec::with_capacity(18);
        for (i, leg) in robot.legs().iter().enumerate() {
            let t = leg.link_transforms(&joints[i]);
            let zero = leg.link_transforms(&[0.0; 3]);
            let mut parent = body;
            let mut parent_pose = body_pose * leg.mount;
            for k in 0..3 {
                let frame_pose = parent_pose * t[k];
                let m = &leg.links[k].mass;
                let handle = world.bodies.insert(rigid_part(&frame_pose, m));
                links[i][k] = handle;
                // Parent ← DH frame at zero angle: the mount for the coxa, else the fixed part
                // of the DH transform.
                let zero_k = if k == 0 { leg.mount * zero[0] } else { zero[k] };
                let (lo, hi) = leg.links[k].limits;
                let data: GenericJoint =
                    GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                        .local_frame1(to_pose(&(zero_k * x_to_z())))
                        .local_frame2(to_pose(&x_to_z()))
                        .limits(JointAxis::AngX, [lo as f32, hi as f32])
                        .motor_model(JointAxis::AngX, MotorModel::ForceBased)
                        .motor_max_force(JointAxis::AngX, params.stall_torque_n_m as f32)
                        .contacts_enabled(false)
                        .build();
                let jh = match params.joints {
                    JointKind::Impulse => JointHandle::Impulse(
                        world.impulse_joints.insert(parent, handle, data, true),
                    ),
                    JointKind::Multibody => JointHandle::Multibody(
                        world
                            .multibody_joints
                            .insert(parent, handle, data, true)
                            .ok_or_else(|| SimError::InvalidParameter {
                                key: "joints",
                                expected: "a tree of multibody joints".into(),
                                found: format!("leg {} link {k} rejected", leg.id),
                            })?,
                    ),
                };
                joint_list.push(Joint {
                    handle: jh,
                    parent,
                    child: handle,
                    zero: zero_k,
                    motor: (f32::NAN, f32::NAN, f32::NAN),
                });
                // Legs as capsules (femur, and the tibia short of the foot ball).
                let next = if k == 2 {
                    leg.foot_in_tibia()
                } else {
                    t[k + 1].translation.vector
                };
                if k >= 1 {
                    let end = if k == 2 {
                        next * hexapod_kinematics::urdf::TIBIA_CYLINDER_FRACTION
                    } else {
                        next
                    };
                    world.colliders.insert_with_parent(
                        robot_part(
                            ColliderBuilder::capsule_from_endpoints(
                                Vector::ZERO,
                                to_vec(&end),
                                hexapod_kinematics::urdf::LIMB_RADIUS_M as f32,
                            ),
                            &params,
                        ),
                        handle,
                        &mut world.bodies,
                    );
                }
                if k == 2 {
                    feet[i] = world.colliders.insert_with_parent(
                        robot_part(
                            ColliderBuilder::ball(params.foot_radius_m as f32)
                                .translation(to_vec(&leg.foot_in_tibia())),
                            &params,
                        ),
                        handle,
                        &mut world.bodies,
                    );
                }
                parent = handle;
                parent_pose = frame_pose;
            }
        }
        // A multibody starts at zero joint coordinates: set them to the initial angles and
        // carry the links there.
        if params.joints == JointKind::Multibody {
            for (n, j) in joint_list.iter().enumerate() {
                if let JointHandle::Multibody(h) = j.handle
                    && let Some((mb, id)) = world.multibody_joints.get_mut(h)
                    && let Some(link) = mb.link_mut(id)
                {
                    link.joint
                        .apply_displacement(&[joints[n / 3][n % 3] as f32]);
                }
            }
            if let Some(JointHandle::Multibody(h)) = joint_list.first().map(|j| j.handle)
                && let Some((mb, _)) = world.multibody_joints.get_mut(h)
            {
                mb.forward_kinematics(&world.bodies, true);
                mb.update_rigid_bodies(&mut world.bodies, true);
            }
        }
        let joints_arr: [[Joint; 3]; 6] =
            std::array::from_fn(|i| std::array::from_fn(|k| joint_list[3 * i + k]));
        let servos = joints.map(|leg| leg.map(ServoState::at));
        let mut m = Self {
            robot,
            params,
            world,
            body,
            links,
            joints: joints_arr,
            feet,
            servos,
            torques: [[0.0; 3]; 6],
            last_qd: [[0.0; 3]; 6],
            last_v: Vector3::zeros(),
            last_w: Vector3::zeros(),
            state: SimState::at_rest(pose, joints),
        };
        m.state.foot_positions = m.robot.feet_in_world(&pose, &joints);
        Ok(m)
    }
}

impl RapierModel {
    /// The robot standing level on its normal foot positions, its foot balls touching the
    /// floor.
    pub fn standing(
        robot: Robot,
        params: RapierParams,
        terrain: &[TerrainConfig],
    ) -> Result<Self, SimError> {
        let q = robot.standing_angles()?;
        let pose = BodyPose::level_at(
            0.0,
            0.0,
            params.floor_z_m + robot.standing_height + params.foot_radius_m,
        );
        Self::new(robot, params, terrain, pose, q)
    }

    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    pub fn params(&self) -> &RapierParams {
        &self.params
    }

    pub fn state(&self) -> &SimState {
        &self.state
    }

    /// Hold the body fixed in space (`true`) or let it move (for single-leg tests on a fixed
    /// base, App. G.1).
    pub fn fix_body(&mut self, fixed: bool) {
        if let Some(b) = self.world.bodies.get_mut(self.body) {
            let kind = if fixed {
                RigidBodyType::Fixed
            } else {
                RigidBodyType::Dynamic
            };
            b.set_body_type(kind, true);
        }
    }

    /// Set the body's velocity (world frame) and angular velocity (body frame); the legs move
    /// with it rigidly.
    pub fn set_velocity(&mut self, velocity: Vector3<f64>, angular_velocity: Vector3<f64>) {
        let rot = self.state.orientation;
        let w = rot * angular_velocity;
        let origin = self.state.position;
        let handles: Vec<RigidBodyHandle> = std::iter::once(self.body)
            .chain(self.links.iter().flatten().copied())
            .collect();
        for h in handles {
            if let Some(b) = self.world.bodies.get_mut(h) {
                let c = from_vec(b.center_of_mass());
                let v = velocity + w.cross(&(c - origin));
                b.set_linvel(to_vec(&v), true);
                b.set_angvel(to_vec(&w), true);
            }
        }
        self.last_v = velocity;
        self.last_w = w;
        self.state.velocity = velocity;
        self.state.angular_velocity = angular_velocity;
    }

    /// Joint angle and rate from the two bodies' poses and angular velocities.
    fn joint_reading(&self, j: &Joint) -> (f64, f64) {
        let (Some(p), Some(c)) = (
            self.world.bodies.get(j.parent),
            self.world.bodies.get(j.child),
        ) else {
            return (0.0, 0.0);
        };
        let rp = from_rot(p.rotation()) * UnitQuaternion::from_rotation_matrix(&j.zero.rotation);
        let rc = from_rot(c.rotation());
        let rel = (rp.inverse() * rc).to_rotation_matrix();
        let m = rel.matrix();
        let angle = m[(1, 0)].atan2(m[(0, 0)]);
        let axis = rc * Vector3::z();
        let rate = (from_vec(c.angvel()) - from_vec(p.angvel())).dot(&axis);
        (angle, rate)
    }

    /// Advance one step of `dt_s` with the given joint targets (rad).
    #[allow(clippy::needless_range_loop)] // leg i, joint k index several arrays
    pub fn step(&mut self, targets: &JointAngles) -> Result<&SimState, SimError> {
        for l in LegId::ALL {
            if targets[l.index()].iter().any(|a| !a.is_finite()) {
                return Err(SimError::InvalidTarget { leg: l });
            }
        }
        let dt = self.params.dt_s;
        let sp = self.params.servo.at_step(dt);
        // The seed's servo model gives the motor's reference angle and speed; the motor is a
        // stiff spring–damper about them (a servo's compliance), capped at the stall torque.
        let (kp, kd) = (
            self.params.motor_stiffness_n_m_rad,
            self.params.motor_damping_n_m_s,
        );
        for i in 0..6 {
            for k in 0..3 {
                let j = self.joints[i][k];
                let limits = self.robot.legs()[i].links[k].limits;
                let s = &mut self.servos[i][k];
                s.step(&sp, targets[i][k], limits, self.torques[i][k]);
                let motor = (s.angle as f32, s.velocity as f32, kp as f32);
                if motor != j.motor {
                    self.joints[i][k].motor = motor;
                    self.write_motor(j.handle, motor, kd as f32);
                }
            }
        }

        self.world.step();

        // Read back.
        let g = self.params.gravity_m_s2;
        let Some(body) = self.world.bodies.get(self.body) else {
            return Err(self.diverged("body", "the body is gone"));
        };
        let position = from_vec(body.translation());
        let orientation = from_rot(body.rotation());
        let rot = orientation.to_rotation_matrix();
        let v = from_vec(body.velocity_at_point(to_vec(&position)));
        let w = from_vec(body.angvel());
        let accel_w = (v - self.last_v) / dt;
        let w_dot_w = (w - self.last_w) / dt;
        let rt = rot.transpose();
        let base = FrameMotion {
            omega: rt * w,
            omega_dot: rt * w_dot_w,
            accel: rt * (accel_w + Vector3::new(0.0, 0.0, g)),
        };

        let mut q_all = [[0.0; 3]; 6];
        let mut qd_all = [[0.0; 3]; 6];
        for i in 0..6 {
            for k in 0..3 {
                let (a, r) = self.joint_reading(&self.joints[i][k]);
                q_all[i][k] = a;
                qd_all[i][k] = r;
            }
        }

        let mut foot_positions = [Vector3::zeros(); 6];
        let mut foot_forces = [Vector3::zeros(); 6];
        let mut in_contact = [false; 6];
        for i in 0..6 {
            let foot = self.feet[i];
            if let Some(c) = self.world.colliders.get(foot) {
                foot_positions[i] = from_vec(c.position().translation);
            }
            let mut f = Vector3::zeros();
            for pair in self.world.narrow_phase.contact_pairs_with(foot) {
                let imp = from_vec(pair.total_impulse());
                f += if pair.collider2 == foot { imp } else { -imp };
            }
            foot_forces[i] = f / dt;
            in_contact[i] = foot_forces[i].norm() > 1e-6;
        }

        for (i, leg) in self.robot.legs().iter().enumerate() {
            let qdd: [f64; 3] = std::array::from_fn(|k| (qd_all[i][k] - self.last_qd[i][k]) / dt);
            let transforms = leg.link_transforms(&q_all[i]);
            let d = self.robot.leg_dynamics_with(
                leg.id,
                &transforms,
                &LegMotion {
                    q: q_all[i],
                    qd: qd_all[i],
                    qdd,
                },
                &base,
                &(rt * foot_forces[i]),
            );
            self.torques[i] = d.torques;
        }

        // The ZMP from the ground reaction: the centre of pressure of the feet's vertical
        // forces (on a flat floor the two are the same point; the reaction is measured, where
        // the ZMP from the bodies' accelerations would need the solver's jittery velocities
        // differenced).
        let (mut fz, mut moment) = (0.0, Vector2::zeros());
        for i in 0..6 {
            if in_contact[i] && foot_forces[i].z > 0.0 {
                fz += foot_forces[i].z;
                moment += foot_positions[i].xy() * foot_forces[i].z;
            }
        }
        let zmp_point = (fz > 1e-6).then(|| moment / fz);

        let step = self.state.step + 1;
        self.last_v = v;
        self.last_w = w;
        self.last_qd = qd_all;
        self.state = SimState {
            step,
            time_s: step as f64 * dt,
            position,
            orientation,
            velocity: v,
            angular_velocity: rt * w,
            joint_angles: q_all,
            joint_velocities: qd_all,
            joint_torques: self.torques,
            foot_positions,
            foot_forces,
            in_contact,
            zmp: zmp_point,
        };
        self.check_divergence()?;
        Ok(&self.state)
    }

    fn write_motor(&mut self, handle: JointHandle, (pos, vel, stiffness): (f32, f32, f32), b: f32) {
        match handle {
            JointHandle::Impulse(h) => {
                if let Some(j) = self.world.impulse_joints.get_mut(h, false) {
                    j.data.set_motor(JointAxis::AngX, pos, vel, stiffness, b);
                }
            }
            JointHandle::Multibody(h) => {
                if let Some((mb, id)) = self.world.multibody_joints.get_mut(h)
                    && let Some(link) = mb.link_mut(id)
                {
                    link.joint
                        .data
                        .set_motor(JointAxis::AngX, pos, vel, stiffness, b);
                }
            }
        }
    }

    fn diverged(&self, body: &str, what: &str) -> SimError {
        SimError::Diverged {
            step: self.state.step,
            time_s: self.state.time_s,
            body: body.to_owned(),
            what: what.to_owned(),
        }
    }

    fn check_divergence(&self) -> Result<(), SimError> {
        let s = &self.state;
        let finite3 = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
        if !finite3(&s.position) || !finite3(&s.velocity) || !finite3(&s.angular_velocity) {
            return Err(self.diverged("body", "position or velocity is not finite"));
        }
        let speed_limit = 10.0;
        if s.velocity.norm() > speed_limit {
            return Err(self.diverged(
                "body",
                &format!(
                    "speed {:.1} m/s exceeds {speed_limit} m/s (blow-up)",
                    s.velocity.norm()
                ),
            ));
        }
        for l in LegId::ALL {
            let i = l.index();
            if s.joint_angles[i].iter().any(|a| !a.is_finite()) {
                return Err(self.diverged(&format!("leg {l}"), "joint angle is not finite"));
            }
            if !finite3(&s.foot_forces[i]) || s.foot_forces[i].norm() > 1e4 {
                return Err(self.diverged(
                    &format!("foot {l}"),
                    &format!("contact force {:?} N", s.foot_forces[i]),
                ));
            }
        }
        Ok(())
    }
}

/// A dynamic rigid body at `pose` with the mass properties of a robot part (its colliders
/// carry no mass).
fn rigid_part(pose: &Transform, m: &hexapod_kinematics::MassProperties) -> RigidBodyBuilder {
    RigidBodyBuilder::dynamic()
        .pose(to_pose(pose))
        .additional_mass_properties(MassProperties::with_inertia_matrix(
            to_vec(&m.com),
            m.mass as f32,
            mat3(&m.inertia),
        ))
        .can_sleep(false)
}

/// A massless collider of the robot, touching only the terrain.
fn robot_part(b: ColliderBuilder, params: &RapierParams) -> ColliderBuilder {
    b.density(0.0)
        .friction(params.friction_coefficient as f32)
        .collision_groups(robot_groups())
}

fn mat3(m: &Matrix3<f64>) -> rapier3d::math::Matrix {
    rapier3d::math::Matrix::from_cols(
        to_vec(&m.column(0).into_owned()),
        to_vec(&m.column(1).into_owned()),
        to_vec(&m.column(2).into_owned()),
    )
}
