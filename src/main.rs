//! `hexapodd`: the hexapod controller binary. It composes the workspace's crates; no
//! algorithm lives here.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use hexapod_kinematics::{
    BodyPose, GRAVITY, LegId, MassPoint, Robot, RobotConfig, SupportPolygon,
    nalgebra::{Vector2, Vector3},
    zmp,
};

/// Controller for the six-legged, 18-servo walking robot of the seed thesis ("Aranya").
///
/// The seed's robot is built in; `--robot FILE` loads another description (TOML, the format of
/// `config/robot.toml`).
#[derive(Debug, Parser)]
#[command(name = "hexapodd", version, about, long_about)]
struct Cli {
    /// Robot description (TOML). Default: the embedded seed robot.
    #[arg(long, global = true, value_name = "FILE")]
    robot: Option<PathBuf>,

    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print the standing pose: per leg the joint angles and the foot position in the body
    /// and world frames, the centre of mass and the static stability margin (the default).
    Pose,
    /// Print the robot description in effect, as TOML.
    Config,
}

fn load(robot: &Option<PathBuf>) -> Result<(Robot, RobotConfig)> {
    match robot {
        Some(path) => {
            let file = path.display().to_string();
            let text =
                std::fs::read_to_string(path).with_context(|| format!("{file}: cannot read"))?;
            let cfg = RobotConfig::parse(&text, &file)?;
            Ok((Robot::from_config(&cfg, &file)?, cfg))
        }
        None => Ok((Robot::seed(), RobotConfig::default_robot())),
    }
}

fn print_pose(robot: &Robot) -> Result<()> {
    let pose: BodyPose = robot.standing_pose();
    let q = robot
        .standing_angles()
        .context("the normal foot positions are not reachable at the standing height")?;
    let feet_body = robot.feet_in_body(&q);
    let feet_world = robot.feet_in_world(&pose, &q);
    println!("{}: standing pose", robot.name);
    println!(
        "body at ({:.4}, {:.4}, {:.4}) m in the world, level; total mass {:.4} kg",
        pose.position.x,
        pose.position.y,
        pose.position.z,
        robot.total_mass()
    );
    println!();
    println!(
        "{:<4} {:>8} {:>8} {:>8}   {:>26}   {:>26}",
        "leg", "coxa°", "femur°", "tibia°", "foot in body frame [m]", "foot in world frame [m]"
    );
    for l in LegId::ALL {
        let [a, b, c] = q[l.index()];
        let fb = feet_body[l.index()];
        let fw = feet_world[l.index()];
        println!(
            "{:<4} {:>8.3} {:>8.3} {:>8.3}   ({:>7.4}, {:>7.4}, {:>7.4})   ({:>7.4}, {:>7.4}, {:>7.4})",
            l.name(),
            a.to_degrees(),
            b.to_degrees(),
            c.to_degrees(),
            fb.x,
            fb.y,
            fb.z,
            fw.x,
            fw.y,
            fw.z
        );
    }
    let com = robot.center_of_mass(&pose, &q);
    let bodies = robot
        .mass_points(&pose, &q)
        .map(|(mass, position)| MassPoint {
            mass,
            position,
            accel: Vector3::zeros(),
        });
    let feet: Vec<Vector2<f64>> = feet_world.iter().map(|p| p.xy()).collect();
    let support = SupportPolygon::from_points(&feet);
    let zmp = zmp(&bodies, GRAVITY, 0.0).context("no vertical load: the ZMP is undefined")?;
    let margin = support
        .stability_margin(&zmp)
        .context("no foot in contact")?;
    println!();
    println!(
        "centre of mass ({:.4}, {:.4}, {:.4}) m; ZMP ({:.4}, {:.4}) m; stability margin {:.4} m",
        com.x, com.y, com.z, zmp.x, zmp.y, margin
    );
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    let (robot, cfg) = load(&cli.robot)?;
    match cli.command.unwrap_or(Command::Pose) {
        Command::Pose => print_pose(&robot),
        Command::Config => {
            print!("{}", cfg.to_toml());
            Ok(())
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hexapodd: {e:#}");
            ExitCode::FAILURE
        }
    }
}
