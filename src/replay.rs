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

/// Every message of the log as (topic, payload), in file order. The `mcap` crate's reader
/// (`sans_io::LinearReader`) is driven here with a record length limit and chunk CRCs checked
/// before a chunk's records are parsed: its `MessageStream` sets no limit on records inside
/// chunks, so a damaged length there makes it allocate whatever the garbage says (a process
/// abort, not an error).
pub(crate) fn messages(bytes: &[u8]) -> mcap::McapResult<Vec<(String, Vec<u8>)>> {
    use mcap::records::Record;
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            // Records inside a chunk may exceed the file's size (they are compressed in it),
            // not by exabytes: 64 times the file, between 16 MiB and 1 GiB.
            .with_record_length_limit(bytes.len().saturating_mul(64).clamp(16 << 20, 1 << 30))
            .with_validate_chunk_crcs(true)
            .with_prevalidate_chunk_crcs(true),
    );
    let mut rest = bytes;
    let mut topics = std::collections::HashMap::new();
    let mut out = Vec::new();
    while let Some(event) = reader.next_event() {
        match event? {
            LinearReadEvent::ReadRequest(need) => {
                let n = need.min(rest.len());
                reader.insert(n).copy_from_slice(&rest[..n]);
                reader.notify_read(n);
                rest = &rest[n..];
            }
            LinearReadEvent::Record { data, opcode } => match mcap::parse_record(opcode, data)? {
                Record::Channel(c) => {
                    topics.insert(c.id, c.topic);
                }
                Record::Message { header, data } => {
                    let topic = topics.get(&header.channel_id).cloned().ok_or(
                        mcap::McapError::UnknownChannel(header.sequence, header.channel_id),
                    )?;
                    out.push((topic, data.into_owned()));
                }
                _ => {}
            },
        }
    }
    Ok(out)
}

pub fn replay(path: &Path) -> Result<Replay> {
    let shown = path.display().to_string();
    let bytes = std::fs::read(path).with_context(|| format!("{shown}: cannot read the log"))?;
    let all = messages(&bytes).map_err(|e| anyhow::anyhow!("{shown}: the log is damaged: {e}"))?;
    let (mut config, mut inputs, mut outputs) = (None, Vec::new(), Vec::new());
    for (topic, data) in &all {
        let bad = |e: serde_json::Error| anyhow::anyhow!("{shown}: {topic}: {e}");
        match topic.as_str() {
            "/run/config" => config = Some(serde_json::from_slice::<RunConfig>(data).map_err(bad)?),
            "/controller/input" => {
                inputs.push(serde_json::from_slice::<ControllerInput>(data).map_err(bad)?)
            }
            "/gait/command" => {
                outputs.push(serde_json::from_slice::<GaitRecord>(data).map_err(bad)?)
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
    let goals = config
        .goals
        .iter()
        .map(|g| crate::run::parse_goal(g))
        .collect();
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
            c.see(
                &goals,
                s.crossroad,
                s.line_end_px.map(|p| Vector2::new(p[0], p[1])),
                s.floor_rgb,
            );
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
