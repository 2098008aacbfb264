//! `hexapodd replay LOG.mcap`: rebuild the controller from the run's recorded configuration, feed
//! it the recorded inputs tick by tick (detections, measured joint angles, foot contacts), and
//! compare every output it produces with the recorded one, bit for bit.

use std::path::Path;
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use hexapod_kinematics::nalgebra::Vector2;
use hexapod_kinematics::{Robot, RobotConfig};

use crate::controller::Controller;
use crate::log::{Command, ControllerInput, GaitRecord, RunConfig};
use crate::perception::Projection;

/// What a replay found.
pub struct Replay {
    pub ticks: usize,
    /// The first tick whose output differs, with a description.
    pub divergence: Option<(u64, String)>,
}

pub fn replay(path: &Path) -> Result<Replay> {
    let shown = path.display().to_string();
    let bytes = std::fs::read(path).with_context(|| format!("{shown}: cannot read the log"))?;
    let stream = mcap::MessageStream::new_with_options(
        &bytes,
        enumset::EnumSet::only(mcap::read::Options::ValidateChunkCrcs),
    )
    .map_err(|e| anyhow::anyhow!("{shown}: not a readable MCAP file: {e}"))?;
    let (mut config, mut inputs, mut outputs) = (None, Vec::new(), Vec::new());
    for m in stream {
        let m = m.map_err(|e| anyhow::anyhow!("{shown}: the log is damaged: {e}"))?;
        let bad = |e: serde_json::Error| anyhow::anyhow!("{shown}: {}: {e}", m.channel.topic);
        match m.channel.topic.as_str() {
            "/run/config" => {
                config = Some(serde_json::from_slice::<RunConfig>(&m.data).map_err(bad)?)
            }
            "/controller/input" => {
                inputs.push(serde_json::from_slice::<ControllerInput>(&m.data).map_err(bad)?)
            }
            "/gait/command" => {
                outputs.push(serde_json::from_slice::<GaitRecord>(&m.data).map_err(bad)?)
            }
            _ => {}
        }
    }
    let config =
        config.with_context(|| format!("{shown}: no /run/config: not a replayable log"))?;
    if inputs.len() != outputs.len() {
        bail!(
            "{shown}: {} controller inputs but {} outputs: the log is incomplete",
            inputs.len(),
            outputs.len()
        );
    }
    let rcfg = RobotConfig::parse(&config.robot_toml, "the log's robot")?;
    let robot = Robot::from_config(&rcfg, "the log's robot")?;
    let course = hexapod_nav::Course::parse(&config.course_toml, "the log's course")?;
    let gait = hexapod_gait::GaitConfig::parse(&config.gait_toml, "the log's gait")?;
    let goals = config.goals.iter().map(|g| crate::parse_goal(g)).collect();
    let cam = crate::run::sim_camera()?;
    let mut c = Controller::new(
        &robot,
        Arc::new(course),
        &gait,
        config.start,
        goals,
        config.step_length_m,
        Projection::Camera(cam.projection()),
    )?;
    let dt = 1.0 / config.control_hz;
    let as_command = |g: &hexapod_kinematics::GaitCommand| Command {
        step_length_m: g.step_length,
        direction_rad: g.direction,
        rotation_rad: g.rotation,
    };
    for (input, logged) in inputs.iter().zip(&outputs) {
        if let Some(s) = &input.seen {
            let goals: Vec<Vector2<f64>> = s.image_px[..s.count.min(s.image_px.len())]
                .iter()
                .map(|p| Vector2::new(p[0], p[1]))
                .collect();
            c.see(&goals, s.crossroad);
        }
        let (out, g) = c.step(dt)?;
        let (requested, granted) = (as_command(&out.gait), as_command(&g.limits.granted));
        if requested != logged.requested
            || granted != logged.granted
            || g.limits.limited() != logged.limited
        {
            return Ok(Replay {
                ticks: input.tick as usize,
                divergence: Some((
                    input.tick,
                    format!(
                        "at t = {:.3} s: logged {:?} → {:?}, replayed {:?} → {:?}",
                        input.time_s, logged.requested, logged.granted, requested, granted
                    ),
                )),
            });
        }
        c.observe(&input.measured, Some(&input.contact));
    }
    Ok(Replay {
        ticks: inputs.len(),
        divergence: None,
    })
}
