//! The scripted tripod walk's joint targets at 50 Hz as CSV (`t` and the 18 angles, legs
//! L1 L2 L3 R1 R2 R3, coxa femur tibia), for running the same walk in another simulator
//! (`benches/mujoco_compare.py`).
//!
//! `cargo run --release -p hexapod-sim --example tripod_targets -- [SECONDS]`

use hexapod_kinematics::Robot;
use hexapod_sim::scenarios::TripodScript;

fn main() {
    let seconds: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    let robot = Robot::seed();
    let script = TripodScript::default();
    let control = 0.02;
    for k in 0..=(seconds / control).round() as usize {
        let t = k as f64 * control;
        let q = script.joints(&robot, t).expect("the script stays in reach");
        let row: Vec<String> = std::iter::once(format!("{t:.3}"))
            .chain(q.iter().flatten().map(|a| format!("{a:.9}")))
            .collect();
        println!("{}", row.join(","));
    }
}
