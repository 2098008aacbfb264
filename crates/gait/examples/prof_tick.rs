use hexapod_gait::{GaitConfig, Generator};
use hexapod_kinematics::{GaitCommand, Robot};
use std::hint::black_box;
fn main() {
    let robot = Robot::seed();
    let cfg = GaitConfig::default_gait();
    let steady_mode = std::env::args().any(|a| a == "steady");
    let n: u64 = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000);
    let mut g = Generator::new(&robot, &cfg).expect("gait");
    let forward = GaitCommand::forward(0.05);
    for _ in 0..200 {
        g.step(&forward, 0.02).unwrap();
    }
    let command = |k: u64| GaitCommand {
        step_length: 0.05 + 0.01 * ((k % 100) as f64 / 100.0),
        direction: 0.1 * ((k % 37) as f64 / 37.0 - 0.5),
        rotation: 0.05 * ((k % 23) as f64 / 23.0 - 0.5),
    };
    let t = std::time::Instant::now();
    for k in 0..n {
        let c = if steady_mode { forward } else { command(k) };
        black_box(g.step(black_box(&c), 0.02).unwrap());
    }
    println!(
        "{:.3} µs per tick",
        t.elapsed().as_secs_f64() * 1e6 / n as f64
    );
}
