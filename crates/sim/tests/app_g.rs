//! The seed's verification scenarios (App. G) with numeric assertions, plus the physics checks
//! the seed never made (momentum and energy in free fall, weight at rest), on the seed's step
//! (0.5 ms) and on the larger step the linearly implicit integrator allows (2 ms).

// Per-foot and per-joint loops index several parallel arrays.
#![allow(clippy::needless_range_loop)]

use std::f64::consts::{FRAC_PI_2, FRAC_PI_3, PI};

use hexapod_kinematics::nalgebra::Vector3;
use hexapod_kinematics::{BodyPose, GRAVITY, LegId, Robot};
use hexapod_sim::scenarios::{TripodScript, single_leg_step};
use hexapod_sim::{FrictionModel, ServoParams, SimParams, ThesisModel};

const STEPS: [f64; 2] = [0.0005, 0.002];

fn params(dt: f64) -> SimParams {
    SimParams {
        dt_s: dt,
        ..SimParams::default()
    }
}

fn max_by(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn coxa_step_traces_a_circle_in_x_y() {
    let robot = Robot::seed();
    let servo = ServoParams::default();
    let run = single_leg_step(
        &robot,
        LegId::L1,
        &servo,
        [0.0; 3],
        [FRAC_PI_2, 0.0, 0.0],
        0.0005,
        1.0,
    );
    let first = run[0];
    let r0 = first.foot.xy().norm();
    for s in &run {
        // On a circle about the coxa axis, at constant height, moving tangentially.
        assert!((s.foot.xy().norm() - r0).abs() < 1e-12);
        assert!((s.foot.z - first.foot.z).abs() < 1e-12);
        assert!(s.foot_velocity.z.abs() < 1e-12);
        assert!(s.foot_velocity.xy().dot(&s.foot.xy()).abs() < 1e-12);
        assert!(s.velocities[0].abs() <= servo.speed_limit_rad_s + 1e-12);
    }
    let last = run.last().unwrap();
    assert!((last.angles[0] - FRAC_PI_2).abs() < 1e-3);
    // A quarter turn: the foot ends where the start rotated by 90° about z puts it.
    let expected = Vector3::new(-first.foot.y, first.foot.x, first.foot.z);
    assert!((last.foot - expected).norm() < 1e-3 * r0);
    // The coxa carries the motion; femur and tibia only hold the leg against gravity, so their
    // torques change by less than the coxa's.
    let coxa = max_by(run.iter().map(|s| s.torques[0].abs()));
    let femur_dyn = max_by(run.iter().map(|s| (s.torques[1] - first.torques[1]).abs()));
    let tibia_dyn = max_by(run.iter().map(|s| (s.torques[2] - first.torques[2]).abs()));
    assert!(
        coxa > femur_dyn && coxa > tibia_dyn,
        "coxa {coxa}, femur {femur_dyn}, tibia {tibia_dyn}"
    );
    // At the fastest point the swinging leg pulls its base outward (centripetal reaction).
    let fastest = run
        .iter()
        .max_by(|a, b| a.velocities[0].abs().total_cmp(&b.velocities[0].abs()))
        .unwrap();
    assert!(fastest.base_force.xy().dot(&fastest.foot.xy()) > 0.0);
}

#[test]
fn femur_step_traces_a_circle_in_the_leg_plane() {
    let robot = Robot::seed();
    let servo = ServoParams::default();
    let leg = robot.leg(LegId::L2);
    let run = single_leg_step(
        &robot,
        LegId::L2,
        &servo,
        [0.0; 3],
        [0.0, FRAC_PI_3, 0.0],
        0.0005,
        1.0,
    );
    let a1 = leg.links[1].a;
    let first = run[0];
    let radius = |p: &Vector3<f64>| ((p.x - a1).powi(2) + p.z.powi(2)).sqrt();
    for s in &run {
        // In the leg's vertical plane (side offset constant), at a fixed distance from the
        // femur axis.
        assert!((s.foot.y - first.foot.y).abs() < 1e-12);
        assert!((radius(&s.foot) - radius(&first.foot)).abs() < 1e-12);
        assert!(s.foot_velocity.y.abs() < 1e-12);
    }
    let last = run.last().unwrap();
    assert!((last.angles[1] - FRAC_PI_3).abs() < 1e-3);
    assert!(last.foot.z > first.foot.z + 0.04, "the foot rises");
    // The coxa's vertical axis sees almost none of the femur's load.
    let coxa = max_by(run.iter().map(|s| s.torques[0].abs()));
    let femur = max_by(run.iter().map(|s| s.torques[1].abs()));
    assert!(coxa < 0.2 * femur, "coxa {coxa}, femur {femur}");
}

#[test]
fn drop_level_lands_on_all_feet_and_settles_without_oscillation() {
    for dt in STEPS {
        let robot = Robot::seed();
        let q = robot.standing_angles().unwrap();
        let mut sim = ThesisModel::new(
            robot.clone(),
            params(dt),
            BodyPose::level_at(0.0, 0.0, 0.25),
            q,
        )
        .unwrap();
        let mut touch = [f64::NAN; 6];
        let mut z_min = f64::INFINITY;
        let mut z_after_min = f64::NEG_INFINITY;
        let mut all_down_at = None;
        let n = (1.5 / dt) as usize;
        for _ in 0..n {
            let s = sim.step(&q).unwrap();
            for i in 0..6 {
                if touch[i].is_nan() && s.in_contact[i] {
                    touch[i] = s.time_s;
                }
            }
            if s.in_contact.iter().all(|&c| c) && all_down_at.is_none() {
                all_down_at = Some(s.time_s);
            }
            if all_down_at.is_some() {
                // Once down, it stays down: no bounce.
                assert!(
                    s.in_contact.iter().all(|&c| c),
                    "dt {dt}: a foot left the floor at {}",
                    s.time_s
                );
                if s.position.z < z_min {
                    z_min = s.position.z;
                    z_after_min = f64::NEG_INFINITY;
                } else {
                    z_after_min = z_after_min.max(s.position.z);
                }
            }
        }
        // Free fall of the feet's 0.10 m: t = sqrt(2 h / g).
        let t_fall = (2.0 * 0.10 / GRAVITY).sqrt();
        let first = touch.iter().cloned().fold(f64::INFINITY, f64::min);
        let last = touch.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        assert!(
            (first - t_fall).abs() < 2.0 * dt + 1e-9,
            "dt {dt}: first touch {first} vs {t_fall}"
        );
        assert!(
            last - first < 0.005,
            "dt {dt}: feet land within 5 ms ({first}–{last})"
        );
        let s = *sim.state();
        // Settled: at rest, level, each foot sunk by its load over k, the loads carry the weight.
        assert!(
            s.velocity.norm() < 1e-4 && s.angular_velocity.norm() < 1e-3,
            "dt {dt}"
        );
        assert!(s.pose().roll.abs() < 1e-3 && s.pose().pitch.abs() < 1e-3);
        let k = sim.params().contact.stiffness_n_m;
        let weight = robot.total_mass() * GRAVITY;
        let total: f64 = s.foot_forces.iter().map(|f| f.z).sum();
        assert!(
            (total - weight).abs() < 1e-3 * weight,
            "dt {dt}: {total} vs {weight}"
        );
        for i in 0..6 {
            let depth = -s.foot_positions[i].z;
            assert!(
                (depth - s.foot_forces[i].z / k).abs() < 0.02 * depth,
                "dt {dt} foot {i}"
            );
            assert!((depth - weight / 6.0 / k).abs() < 0.25 * weight / 6.0 / k);
        }
        // Critically damped contact: the rebound above the final height after the deepest
        // compression is a small fraction of that compression.
        let final_z = s.position.z;
        let compression = final_z - z_min;
        assert!(compression > 0.0);
        assert!(
            z_after_min - final_z < 0.1 * compression,
            "dt {dt}: rebound {} of {compression}",
            z_after_min - final_z
        );
    }
}

#[test]
fn drop_rolled_lands_on_the_low_side_first_then_settles_level() {
    for dt in STEPS {
        let robot = Robot::seed();
        let q = robot.standing_angles().unwrap();
        // Positive roll lowers the right side.
        let pose = BodyPose::new(Vector3::new(0.0, 0.0, 0.25), 0.0, 0.0, PI / 6.0);
        let mut sim = ThesisModel::new(robot.clone(), params(dt), pose, q).unwrap();
        let mut touch = [f64::NAN; 6];
        for _ in 0..(2.5 / dt) as usize {
            let s = sim.step(&q).unwrap();
            for i in 0..6 {
                if touch[i].is_nan() && s.in_contact[i] {
                    touch[i] = s.time_s;
                }
            }
        }
        let right = [LegId::R1, LegId::R2, LegId::R3].map(|l| touch[l.index()]);
        let left = [LegId::L1, LegId::L2, LegId::L3].map(|l| touch[l.index()]);
        let first_right = right.iter().cloned().fold(f64::INFINITY, f64::min);
        let first_left = left.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!(
            first_left > first_right + 0.05,
            "dt {dt}: right {right:?}, left {left:?}"
        );
        let s = sim.state();
        assert!(s.in_contact.iter().all(|&c| c));
        assert!(
            s.pose().roll.abs() < 1e-3 && s.pose().pitch.abs() < 1e-3,
            "dt {dt}: {:?}",
            s.pose()
        );
        assert!(s.velocity.norm() < 1e-3);
    }
}

#[test]
fn extending_one_leg_lifts_that_side() {
    for dt in STEPS {
        let robot = Robot::seed();
        let q0 = robot.standing_angles().unwrap();
        let mut sim = ThesisModel::standing(robot.clone(), params(dt)).unwrap();
        sim.run(&q0, 0.2).unwrap();
        // App. G.2.3: at t = 0.2 s the left middle leg pushes its foot 2 cm down.
        let mut feet = *robot.normal_feet();
        feet[LegId::L2.index()].z -= 0.02;
        let q1 = robot.ik_body(&feet).unwrap();
        let s = *sim.run(&q1, 1.0).unwrap();
        // The left side rises: positive roll; L1 and L3 lift off; the body stands on L2 and the
        // right legs, still statically stable.
        let l2 = robot.normal_foot(LegId::L2);
        let pivot_y = robot.normal_foot(LegId::R2).y;
        let geometric = (0.02 / (l2.y - pivot_y)).atan();
        assert!(
            s.pose().roll > 0.5 * geometric && s.pose().roll < 2.0 * geometric,
            "dt {dt}: roll {} vs {geometric}",
            s.pose().roll
        );
        assert!(!s.in_contact[LegId::L1.index()] && !s.in_contact[LegId::L3.index()]);
        assert!(s.foot_forces[LegId::L2.index()].z > 0.3 * robot.total_mass() * GRAVITY);
        assert!(s.stability_margin().unwrap() > 0.0);
        let joints = s.joint_angles[LegId::L2.index()];
        for j in 0..3 {
            assert!(
                (joints[j] - q1[LegId::L2.index()][j]).abs() < 1e-3,
                "dt {dt}: joint {j} at {} of {}",
                joints[j],
                q1[LegId::L2.index()][j]
            );
        }
    }
}

/// Walk the scripted tripod gait for `cycles` after a warm-up cycle; returns the average x
/// speed, the largest |y| and |yaw|, and the mean per-cycle yaw range (the wobble), rad.
fn walk(params: SimParams, script: &TripodScript, cycles: usize) -> (f64, f64, f64, f64) {
    let robot = Robot::seed();
    let mut sim = ThesisModel::standing(robot.clone(), params).unwrap();
    let dt = params.dt_s;
    let warm = 0.5 + script.period_s;
    let per_cycle = (script.period_s / dt).round() as usize;
    let n_warm = (warm / dt).round() as usize;
    let mut t = 0.0;
    for k in 0..n_warm {
        t = k as f64 * dt;
        sim.step(&script.joints(&robot, t).unwrap()).unwrap();
    }
    let x0 = sim.state().position.x;
    let (mut y_max, mut yaw_max, mut wobble) = (0.0f64, 0.0f64, 0.0);
    for c in 0..cycles {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for k in 0..per_cycle {
            t = warm + (c * per_cycle + k) as f64 * dt;
            let s = sim.step(&script.joints(&robot, t).unwrap()).unwrap();
            y_max = y_max.max(s.position.y.abs());
            yaw_max = yaw_max.max(s.pose().yaw.abs());
            lo = lo.min(s.pose().yaw);
            hi = hi.max(s.pose().yaw);
        }
        wobble += (hi - lo) / cycles as f64;
    }
    let _ = t;
    let speed = (sim.state().position.x - x0) / (cycles as f64 * script.period_s);
    (speed, y_max, yaw_max, wobble)
}

#[test]
fn open_loop_tripod_walks_at_the_commanded_rate() {
    // App. G.2.4: 0.10 m per gait cycle (two 0.05 m strokes), 1 s cycles.
    let script = TripodScript::default();
    assert!((script.speed_m_s() - 0.10).abs() < 1e-12);
    for dt in STEPS {
        let (speed, y_max, yaw_max, _) = walk(params(dt), &script, 5);
        assert!((speed - 0.10).abs() < 0.015, "dt {dt}: {speed} m/s");
        assert!(y_max < 0.01, "dt {dt}: lateral drift {y_max} m");
        assert!(
            yaw_max < 1f64.to_radians(),
            "dt {dt}: yaw {}°",
            yaw_max.to_degrees()
        );
    }
}

#[test]
fn stick_slip_friction_removes_the_viscous_yaw_wobble() {
    // App. G.3: viscous-only friction lets the stance feet creep under the swinging legs'
    // reaction, so the heading wobbles every half cycle; stick–slip friction holds them.
    let script = TripodScript::default();
    let mut viscous = params(0.0005);
    viscous.contact.friction = FrictionModel::Viscous;
    let mut stick = viscous;
    stick.contact.friction = FrictionModel::StickSlip;
    let (_, _, _, w_viscous) = walk(viscous, &script, 4);
    let (speed, _, _, w_stick) = walk(stick, &script, 4);
    assert!(w_viscous > 0.0);
    assert!(
        w_stick < 0.5 * w_viscous,
        "wobble: viscous {}°, stick–slip {}°",
        w_viscous.to_degrees(),
        w_stick.to_degrees()
    );
    assert!(
        (speed - 0.10).abs() < 0.015,
        "stick–slip walks too: {speed}"
    );
}

/// Positions of all 19 centres of mass.
fn mass_points(robot: &Robot, sim: &ThesisModel) -> [(f64, Vector3<f64>); 19] {
    let s = sim.state();
    robot.mass_points(&s.pose(), &s.joint_angles)
}

#[test]
fn free_fall_conserves_momentum_with_the_legs_moving() {
    // In the air the only external force is gravity: the centre of mass falls at exactly g
    // whatever the legs do, and the angular momentum about it is constant.
    for dt in STEPS {
        let robot = Robot::seed();
        let q0 = robot.standing_angles().unwrap();
        let mut sim = ThesisModel::new(
            robot.clone(),
            params(dt),
            BodyPose::level_at(0.0, 0.0, 5.0),
            q0,
        )
        .unwrap();
        sim.set_velocity(Vector3::new(0.3, -0.2, 1.0), Vector3::new(0.5, -1.0, 2.0));
        let mut com = Vec::new();
        let n = (0.4 / dt) as usize;
        for k in 0..n {
            let t = k as f64 * dt;
            // Legs waving: every joint on its own sine.
            let mut q = q0;
            for (i, leg) in q.iter_mut().enumerate() {
                for (j, a) in leg.iter_mut().enumerate() {
                    *a += 0.4 * (7.0 * t + i as f64 + 2.0 * j as f64).sin();
                }
            }
            sim.step(&q).unwrap();
            let pts = mass_points(&robot, &sim);
            let m: f64 = pts.iter().map(|p| p.0).sum();
            com.push(pts.iter().map(|(mi, p)| p * *mi).sum::<Vector3<f64>>() / m);
        }
        // Second differences of the CoM track: −g in z, zero in x and y.
        let mut worst = 0.0f64;
        for k in 1..com.len() - 1 {
            let a = (com[k + 1] - 2.0 * com[k] + com[k - 1]) / (dt * dt);
            worst = worst.max((a - Vector3::new(0.0, 0.0, -GRAVITY)).norm());
        }
        assert!(
            worst < 0.01 * GRAVITY,
            "dt {dt}: CoM acceleration off by {worst} m/s²"
        );
    }
}

#[test]
fn free_fall_with_frozen_legs_conserves_energy() {
    // A tumbling rigid robot in free fall: kinetic + potential energy constant.
    let robot = Robot::seed();
    let q = robot.standing_angles().unwrap();
    let dt = 0.0005;
    let mut sim = ThesisModel::new(
        robot.clone(),
        params(dt),
        BodyPose::level_at(0.0, 0.0, 5.0),
        q,
    )
    .unwrap();
    sim.set_velocity(Vector3::new(0.5, 0.0, 2.0), Vector3::new(1.5, -2.0, 3.0));
    let mut frames = Vec::new();
    for _ in 0..(0.5 / dt) as usize {
        sim.step(&q).unwrap();
        frames.push((
            mass_points(&robot, &sim),
            sim.state().angular_velocity,
            sim.state().orientation,
        ));
    }
    // Energy by finite differences of the 19 positions and each part's own spin.
    let energy = |k: usize| {
        let (pts, omega_b, orient) = &frames[k];
        let mut e = 0.0;
        for (n, (m, p)) in pts.iter().enumerate() {
            let v = (frames[k + 1].0[n].1 - frames[k - 1].0[n].1) / (2.0 * dt);
            e += 0.5 * m * v.norm_squared() + m * GRAVITY * p.z;
        }
        // Rotational energy of each part about its own centre: legs frozen, so all spin at ω.
        let mut inertia = robot.body.inertia;
        for (i, leg) in robot.legs().iter().enumerate() {
            let fr = leg.frames(&q[i]);
            for k in 0..3 {
                let r = leg.mount.rotation.matrix() * fr.links[k].rotation.matrix();
                inertia += r * leg.links[k].mass.inertia * r.transpose();
            }
        }
        let _ = orient;
        e + 0.5 * omega_b.dot(&(inertia * omega_b))
    };
    let e0 = energy(1);
    let e1 = energy(frames.len() - 2);
    assert!((e1 - e0).abs() < 1e-4 * e0.abs(), "energy {e0} → {e1}");
}

#[test]
fn same_inputs_give_the_same_bits() {
    let robot = Robot::seed();
    let script = TripodScript::default();
    let run = || {
        let mut sim = ThesisModel::standing(robot.clone(), params(0.0005)).unwrap();
        for k in 0..2000 {
            sim.step(&script.joints(&robot, k as f64 * 0.0005).unwrap())
                .unwrap();
        }
        *sim.state()
    };
    let (a, b) = (run(), run());
    assert_eq!(a.position.x.to_bits(), b.position.x.to_bits());
    assert_eq!(
        a.orientation.coords.map(f64::to_bits),
        b.orientation.coords.map(f64::to_bits)
    );
    assert_eq!(a, b);
}

/// The reported ZMP against the centre of pressure of the contact forces, `Σ pᵢ Fzᵢ / Σ Fzᵢ`:
/// for a robot on flat ground the two are the same point (the floor's moment about it is zero),
/// up to the links' rotational inertia, which the seed's ZMP leaves out, and the feet's
/// sinkage. Standing: within 1 µm (measured 3·10⁻¹⁴ m); walking the scripted tripod, RMS: within
/// 1.7 mm at 0.5 ms and 5 mm at 2 ms (measured 1.25 and 3.7 mm; leaving the links' angular
/// acceleration correction out of the ZMP makes the first 2.2 mm).
#[test]
fn the_zmp_is_the_centre_of_pressure() {
    let robot = Robot::seed();
    let script = TripodScript::default();
    for (dt, walking_rms) in [(0.0005, 0.0017), (0.002, 0.005)] {
        // Turned, so that body and world axes differ.
        let q0 = robot.standing_angles().unwrap();
        let pose = BodyPose::new(Vector3::new(0.0, 0.0, robot.standing_height), 2.0, 0.0, 0.0);
        let mut sim = ThesisModel::new(robot.clone(), params(dt), pose, q0).unwrap();
        let offset = |s: &hexapod_sim::SimState| {
            let (mut moment, mut load) = (Vector3::zeros(), 0.0);
            for i in 0..6 {
                if s.in_contact[i] {
                    moment += s.foot_positions[i] * s.foot_forces[i].z;
                    load += s.foot_forces[i].z;
                }
            }
            (moment.xy() / load - s.zmp.unwrap()).norm()
        };
        let standing = offset(sim.run(&q0, 1.0).unwrap());
        assert!(standing < 1e-6, "dt {dt}: standing, {standing} m");
        let (mut sum, mut n) = (0.0, 0);
        for k in 0..(4.0 / dt) as usize {
            let s = sim
                .step(&script.joints(&robot, k as f64 * dt).unwrap())
                .unwrap();
            sum += offset(s).powi(2);
            n += 1;
        }
        let rms = (sum / n as f64).sqrt();
        assert!(rms < walking_rms, "dt {dt}: walking, {rms} m RMS");
    }
}
