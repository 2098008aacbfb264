//! The steepest ramp the rapier robot walks up with the open-loop tripod gait (the seed's
//! requirement: 9° up; its real robot managed about 10°).
//!
//! `cargo run --release -p hexapod-sim --example slope_sweep`
//!
//! For each slope: a 0.6 m ramp (run) from x = 1.0 m onto a plateau; the robot starts at
//! x = 0.6 m and walks 0.10 m/s for 22 s. It climbs when its body reaches the plateau's height
//! and gets onto the plateau without tipping (|roll|, |pitch| below 0.6 rad).

use hexapod_kinematics::{BodyPose, Robot};
use hexapod_nav::{BlockConfig, RampConfig, TerrainConfig};
use hexapod_sim::scenarios::TripodScript;
use hexapod_sim::{RapierModel, RapierParams};

fn climbs(slope_deg: f64, friction: f64) -> (bool, f64) {
    let robot = Robot::seed();
    let slope = slope_deg.to_radians();
    let run = 0.6;
    let top = run * slope.tan();
    let terrain = vec![
        TerrainConfig::Ramp(RampConfig {
            start: [1.0, 0.0],
            heading_rad: 0.0,
            length_m: run,
            width_m: 0.8,
            slope_rad: slope,
            base_z_m: 0.0,
        }),
        TerrainConfig::Block(BlockConfig {
            center: [1.0 + run + 0.75, 0.0],
            size_m: [1.5, 0.8],
            heading_rad: 0.0,
            height_m: top,
        }),
    ];
    let p = RapierParams {
        friction_coefficient: friction,
        ..RapierParams::default()
    };
    let q = robot.standing_angles().expect("standing");
    let pose = BodyPose::level_at(0.6, 0.0, robot.standing_height + p.foot_radius_m);
    let mut sim = RapierModel::new(robot.clone(), p, &terrain, pose, q).expect("valid");
    let script = TripodScript {
        step_length_m: 0.05,
        period_s: 1.0,
        lift_m: 0.04,
    };
    let mut targets = q;
    let mut tilt = 0.0f64;
    for k in 0..22_000 {
        if k % 20 == 0 {
            targets = script.joints(&robot, k as f64 * 0.001).unwrap_or(targets);
        }
        match sim.step(&targets) {
            Ok(s) => tilt = tilt.max(s.pose().roll.abs().max(s.pose().pitch.abs())),
            Err(_) => return (false, tilt),
        }
    }
    let s = sim.state();
    let on_top =
        s.position.x > 1.0 + run + 0.15 && s.position.z > top + robot.standing_height - 0.01;
    (on_top && tilt < 0.6, tilt)
}

fn main() {
    for friction in [0.6, 1.0] {
        let mut steepest = None;
        for deg in (6..=30).step_by(2) {
            let (ok, tilt) = climbs(f64::from(deg), friction);
            println!(
                "μ = {friction}: {deg:2}° {} (largest tilt {:.1}°)",
                if ok { "climbed" } else { "failed" },
                tilt.to_degrees()
            );
            if ok {
                steepest = Some(deg);
            } else {
                break;
            }
        }
        match steepest {
            Some(d) => println!("μ = {friction}: steepest slope climbed {d}°"),
            None => println!("μ = {friction}: no slope climbed"),
        }
    }
}
