//! MCAP logging on its own thread behind a bounded channel: the control loop hands over small
//! fixed-size records with `try_send` (never blocking, never allocating) and counts what it had
//! to drop; the logger thread serializes them as JSON and writes zstd-compressed chunks.
//!
//! Topics:
//! - `/tf` (`foxglove.FrameTransform`): world → body, so Foxglove's 3D panel follows the robot;
//! - `/sim/truth`: ground-truth pose, ZMP margin and foot contacts (simulation);
//! - `/gait/command`: the command the mission asked for and the one the gait granted;
//! - `/vision/goals`: the detected goal points, image px and floor m;
//! - `/mission/status`: goal, edge and command indices and the state;
//! - `/run/config` (once) and `/controller/input` (every tick): what the controller was given,
//!   so `hexapodd replay` can run it again and compare its outputs bit for bit;
//! - `/scene/course` and `/scene/robot` (once, `foxglove.SceneUpdate`): the tape and nodes, and
//!   the robot's links and the camera's field of view as primitives locked to the frames `/tf`
//!   and `/tf/legs` move (a live client that subscribes later is sent them again);
//! - `/camera/image` (`foxglove.CompressedImage`, JPEG, at `--image-hz`) and
//!   `/camera/annotations` (`foxglove.ImageAnnotations`, every frame): what the camera saw and
//!   the goal points vision found in it;
//! - `/log` (`foxglove.Log`): the mission's events.
//!
//! The JSON channels carry a JSON Schema: Foxglove's published one for
//! `foxglove.FrameTransform`, generated from the Rust types (schemars) for the project's own
//! topics. The scene, image, annotation and log channels are protobuf, with the `foxglove`
//! crate's schemas (file descriptor sets).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;

use anyhow::{Context, Result};
use foxglove::Encode;
use hexapod_kinematics::{ImageFrame, Robot};
use hexapod_nav::Course;
use schemars::JsonSchema;
use serde::Serialize;

/// Most goal points a record carries.
pub const MAX_GOALS: usize = 8;

/// Ground truth of a simulated tick.
#[derive(Debug, Clone, Copy, Serialize, JsonSchema)]
pub struct Truth {
    /// Simulated time, s.
    pub time_s: f64,
    /// Body position in the world, m.
    pub position: [f64; 3],
    /// Body orientation: roll, pitch, yaw (Z-Y-X), rad.
    pub rpy: [f64; 3],
    /// Static stability margin of the ZMP, m (negative outside the support polygon).
    pub zmp_margin_m: Option<f64>,
    /// Feet on the ground, L1 … R3.
    pub in_contact: [bool; 6],
    /// Distance of the body centre from the nearest tape, m.
    pub tape_distance_m: f64,
    /// Joint angles, rad (L1 … R3; coxa, femur, tibia).
    pub joints: [[f64; 3]; 6],
    /// Joint torques, N m (L1 … R3; coxa, femur, tibia).
    pub torques: [[f64; 3]; 6],
    /// Contact force on each foot, N (world frame; zero in the air).
    pub foot_forces: [[f64; 3]; 6],
}

impl Truth {
    /// Foot forces as arrays.
    pub fn forces(f: &[hexapod_kinematics::nalgebra::Vector3<f64>; 6]) -> [[f64; 3]; 6] {
        f.map(|v| [v.x, v.y, v.z])
    }
}

/// A gait command (v per step, φ, θ per step; m and rad).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize, JsonSchema)]
pub struct Command {
    pub step_length_m: f64,
    pub direction_rad: f64,
    pub rotation_rad: f64,
}

/// The joint targets sent to the servos (on the real robot, where there is no ground truth).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
pub struct TargetsRecord {
    /// Time since the loop started, s.
    pub time_s: f64,
    /// Joint targets, rad (L1 … R3; coxa, femur, tibia).
    pub joints: [[f64; 3]; 6],
}

/// What the mission asked and what the gait granted.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize, JsonSchema)]
pub struct GaitRecord {
    pub time_s: f64,
    pub requested: Command,
    pub granted: Command,
    /// Whether the constraints lowered v or θ.
    pub limited: bool,
}

/// The goal points of one camera frame.
#[derive(Debug, Clone, Copy, Serialize, JsonSchema)]
pub struct VisionRecord {
    /// Capture time, s.
    pub time_s: f64,
    pub count: usize,
    /// Goal points in image px (the first `count` are valid).
    pub image_px: [[f64; 2]; MAX_GOALS],
    pub crossroad: bool,
}

/// The mission's state.
#[derive(Debug, Clone, Copy, Serialize, JsonSchema)]
pub struct MissionRecord {
    pub time_s: f64,
    /// 0 running, 1 finished, 2 stopped.
    pub state: u8,
    /// Index of the goal being pursued.
    pub goal: Option<usize>,
    /// Index of the edge being travelled.
    pub edge: Option<usize>,
    /// Index of the command in the edge's queue.
    pub command: Option<usize>,
}

/// Where the mission believes the body is: dead reckoning from the last fix, world frame.
#[derive(Debug, Clone, Copy, Serialize, JsonSchema)]
pub struct EstimateRecord {
    pub time_s: f64,
    /// Estimated position, m.
    pub position: [f64; 2],
    /// Estimated heading, rad (counter-clockwise from +x).
    pub heading_rad: f64,
    /// The node of the last fix.
    pub node: usize,
    /// Distance dead-reckoned since that fix, m.
    pub since_fix_m: f64,
}

/// What a run was started with: enough to rebuild the controller for a replay.
#[derive(Debug, Clone, Serialize, serde::Deserialize, JsonSchema)]
pub struct RunConfig {
    pub robot_toml: String,
    pub course_toml: String,
    pub gait_toml: String,
    pub start: u32,
    /// Node ids, or edge names.
    pub goals: Vec<String>,
    pub step_length_m: f64,
    pub control_hz: f64,
    /// The simulated plant's randomized draw (`hexapod_sim::WorldDraw` as JSON), when the run
    /// was on a randomized robot and world; none for the nominal one or on hardware.
    #[serde(default)]
    pub world: Option<serde_json::Value>,
}

/// The controller's inputs of one tick: the detection it saw (if a frame arrived) and the joint
/// angles and foot contacts it observed after the period.
#[derive(Debug, Clone, Copy, Serialize, serde::Deserialize, JsonSchema)]
pub struct ControllerInput {
    pub tick: u64,
    pub time_s: f64,
    pub seen: Option<Seen>,
    pub measured: [[f64; 3]; 6],
    pub contact: [bool; 6],
}

/// A detection as the controller takes it: goal points in image px, the crossroad flag and the
/// line's end in view.
#[derive(Debug, Clone, Copy, Serialize, serde::Deserialize, JsonSchema)]
pub struct Seen {
    pub count: usize,
    pub image_px: [[f64; 2]; MAX_GOALS],
    pub crossroad: bool,
    /// Where the line ends in view (a dead end), image px.
    pub line_end_px: Option<[f64; 2]>,
    /// The floor's colour just ahead (mean RGB, 0–255).
    #[serde(default)]
    pub floor_rgb: Option<[f64; 3]>,
}

/// One record from the loop. Records travel by value through the bounded channel: boxing the
/// large ones would allocate in the control loop.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)]
pub enum Record {
    Config(Box<RunConfig>),
    Input(ControllerInput),
    Truth(Truth),
    Gait(GaitRecord),
    Vision(VisionRecord),
    Mission(MissionRecord),
    Estimate(EstimateRecord),
    Targets(TargetsRecord),
    /// The course, once at the start (drawn as `/scene/course`).
    Scene(Arc<Course>),
    /// A camera frame from the logger's pool (see [`Logger::log_image`]).
    Image(Box<ImageFrame>),
}

/// Camera frames cycling between the loop and the logger thread.
const IMAGE_SLOTS: usize = 4;

/// The loop's end of the logger.
pub struct Logger {
    tx: Option<SyncSender<Record>>,
    thread: Option<JoinHandle<Result<u64>>>,
    dropped: u64,
    path: PathBuf,
    blocking: bool,
    /// Frames the logger has handed back, ready to be filled, and the way back to that pool
    /// for a frame the channel had no room for.
    free_images: Receiver<Box<ImageFrame>>,
    return_images: SyncSender<Box<ImageFrame>>,
    image_period_s: f64,
    next_image_s: f64,
}

/// Foxglove's `foxglove.FrameTransforms` (a list of transforms), built around the single one.
fn frame_transforms_schema() -> String {
    let one = FRAME_TRANSFORM_SCHEMA.replacen(r#""title": "foxglove.FrameTransform","#, "", 1);
    format!(
        r#"{{"title": "foxglove.FrameTransforms", "description": "An array of FrameTransform messages", "$comment": "Generated by https://github.com/foxglove/foxglove-sdk", "type": "object", "properties": {{"transforms": {{"type": "array", "items": {one}, "description": "Array of transforms"}}}}}}"#
    )
}

/// The transforms of every leg link for joint angles `q`, as `foxglove.FrameTransforms` JSON:
/// body → `L1_coxa` → `L1_femur` → `L1_tibia` …, the frame ids and joint frames of
/// `hexapodd urdf` (each link's frame is its joint's zero-angle origin turned about z by the
/// angle), so Foxglove's 3D panel moves the URDF with them.
fn leg_transforms(robot: &Robot, q: &[[f64; 3]; 6], time_s: f64, out: &mut String) {
    use std::fmt::Write;
    out.clear();
    out.push_str(r#"{"transforms":["#);
    let (sec, nsec) = (
        time_s.floor().max(0.0) as u64,
        (time_s.fract().max(0.0) * 1e9) as u64,
    );
    for (i, leg) in robot.legs().iter().enumerate() {
        let t = leg.link_transforms(&q[i]);
        for (k, tk) in t.iter().enumerate() {
            let tk = if k == 0 { leg.mount * tk } else { *tk };
            let parent = if k == 0 {
                "body".to_owned()
            } else {
                hexapod_kinematics::urdf::link_name(leg.id, k - 1)
            };
            let child = hexapod_kinematics::urdf::link_name(leg.id, k);
            let p = tk.translation.vector;
            let r =
                hexapod_kinematics::nalgebra::UnitQuaternion::from_rotation_matrix(&tk.rotation);
            if i > 0 || k > 0 {
                out.push(',');
            }
            let _ = write!(
                out,
                r#"{{"timestamp":{{"sec":{sec},"nsec":{nsec}}},"parent_frame_id":"{parent}","child_frame_id":"{child}","translation":{{"x":{},"y":{},"z":{}}},"rotation":{{"x":{},"y":{},"z":{},"w":{}}}}}"#,
                p.x, p.y, p.z, r.i, r.j, r.k, r.w
            );
        }
    }
    out.push_str("]}");
}

/// Foxglove's `foxglove.FrameTransform` JSON Schema (as published with the Foxglove schemas).
const FRAME_TRANSFORM_SCHEMA: &str = r#"{
  "title": "foxglove.FrameTransform",
  "description": "A transform between two reference frames in 3D space",
  "$comment": "Generated by https://github.com/foxglove/foxglove-sdk",
  "type": "object",
  "properties": {
    "timestamp": {"type": "object", "title": "time", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}, "description": "Timestamp of transform"},
    "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
    "child_frame_id": {"type": "string", "description": "Name of the child frame"},
    "translation": {"title": "foxglove.Vector3", "type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}, "description": "Translation component of the transform"},
    "rotation": {"title": "foxglove.Quaternion", "type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}, "description": "Rotation component of the transform"}
  }
}"#;

fn ns(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

impl Logger {
    /// Start the logger thread writing to `path`; `capacity` records may wait in the channel.
    /// `blocking`: wait for room instead of dropping (simulation, where time is the loop's own
    /// and the log must be complete and reproducible).
    /// With `live` every record also goes out on the same topic, with the same schema, to
    /// Foxglove WebSocket clients of a server started by [`serve_live`].
    pub fn start(
        path: &Path,
        capacity: usize,
        blocking: bool,
        robot: &Robot,
        live: bool,
    ) -> Result<Self> {
        let file = File::create(path)
            .with_context(|| format!("{}: cannot create the log", path.display()))?;
        let (tx, rx) = sync_channel(capacity);
        let (free_tx, free_images) = sync_channel(IMAGE_SLOTS);
        for _ in 0..IMAGE_SLOTS {
            let _ = free_tx.try_send(Box::default());
        }
        let shown = path.display().to_string();
        let robot = robot.clone();
        let return_images = free_tx.clone();
        let thread = std::thread::Builder::new()
            .name("mcap-logger".into())
            .spawn(move || write_log(BufWriter::new(file), rx, free_tx, shown, robot, live))
            .context("starting the logger thread")?;
        Ok(Self {
            tx: Some(tx),
            thread: Some(thread),
            dropped: 0,
            path: path.to_owned(),
            blocking,
            free_images,
            return_images,
            image_period_s: f64::INFINITY,
            next_image_s: f64::NEG_INFINITY,
        })
    }

    /// Log camera frames at most `hz` times a second of their capture time (0: none).
    pub fn set_image_rate(&mut self, hz: f64) {
        self.image_period_s = if hz > 0.0 { 1.0 / hz } else { f64::INFINITY };
    }

    /// Hand a camera frame to the logger when one is due: it is copied into a frame of the
    /// logger's pool (allocating only the first time each pool frame is filled). Non-blocking
    /// loggers skip the frame, counted as dropped, when no pool frame is free or the channel is
    /// full (the pool frame goes back to the pool); blocking ones (simulation, whose logs must
    /// not depend on timing) wait.
    pub fn log_image(&mut self, frame: &ImageFrame) {
        if !self.image_period_s.is_finite() || frame.time_s < self.next_image_s {
            return;
        }
        let slot = if self.blocking {
            self.free_images.recv().ok()
        } else {
            self.free_images.try_recv().ok()
        };
        let Some(mut slot) = slot else {
            self.dropped += 1;
            return;
        };
        slot.width = frame.width;
        slot.height = frame.height;
        slot.time_s = frame.time_s;
        slot.rgb.clear();
        slot.rgb.extend_from_slice(&frame.rgb);
        // Every period on the capture clock; after a gap, a period after this frame.
        let next = self.next_image_s + self.image_period_s;
        self.next_image_s = if next.is_finite() && next > frame.time_s {
            next
        } else {
            frame.time_s + self.image_period_s
        };
        if self.blocking {
            self.log(Record::Image(slot));
            return;
        }
        if let Some(tx) = &self.tx {
            match tx.try_send(Record::Image(slot)) {
                Ok(()) => {}
                Err(TrySendError::Full(r)) | Err(TrySendError::Disconnected(r)) => {
                    self.dropped += 1;
                    if let Record::Image(slot) = r {
                        let _ = self.return_images.try_send(slot);
                    }
                }
            }
        }
    }

    /// Hand a record to the logger; never blocks.
    pub fn log(&mut self, r: Record) {
        if let Some(tx) = &self.tx {
            if self.blocking {
                if tx.send(r).is_err() {
                    self.dropped += 1;
                }
                return;
            }
            match tx.try_send(r) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                    self.dropped += 1
                }
            }
        }
    }

    /// Records the loop could not hand over.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Close the channel, let the thread write everything and the summary; returns the number of
    /// messages written.
    pub fn finish(mut self) -> Result<u64> {
        self.tx = None;
        match self.thread.take() {
            Some(t) => t
                .join()
                .map_err(|_| anyhow::anyhow!("the logger thread panicked"))?,
            None => Ok(0),
        }
    }
}

/// The WebSocket subprotocols the live server accepts: the `foxglove` SDK's own, hard-wired in
/// its handshake (0.30.3: `websocket/handshake.rs`), with no setting to add another. Clients
/// that offer only the older `foxglove.websocket.v1` are refused with HTTP 400.
pub const LIVE_SUBPROTOCOLS: [&str; 2] = ["foxglove.sdk.v1", "foxglove.sdk.v1.1"];

/// What a refused client's failed handshake means, printed on the server's stderr (the
/// client itself only sees the SDK's HTTP 400).
const REFUSED: &str = "this server speaks the Foxglove WebSocket subprotocols foxglove.sdk.v1 \
    and foxglove.sdk.v1.1 only; a client that offers just foxglove.websocket.v1 (Lichtblick, \
    older Foxglove Studio builds, @foxglove/ws-protocol) gets HTTP 400: connect with the \
    Foxglove app, or open the MCAP log when the run ends";

/// The scenes are published once, when the run starts; a client that subscribes later is sent
/// the latest of each by [`SceneOnSubscribe`], on its own, with the newest log time, so its
/// timeline does not go back. Shared between the server's listener and the logger thread.
#[derive(Default)]
struct Latched {
    scenes: std::sync::Mutex<Vec<(Arc<foxglove::RawChannel>, Vec<u8>)>>,
    /// Log time of the newest message served, ns.
    now_ns: std::sync::atomic::AtomicU64,
}

impl Latched {
    fn keep(&self, channel: &Arc<foxglove::RawChannel>, data: &[u8]) {
        let mut scenes = self.scenes.lock().unwrap_or_else(|e| e.into_inner());
        match scenes.iter_mut().find(|(c, _)| c.id() == channel.id()) {
            Some((_, d)) => {
                d.clear();
                d.extend_from_slice(data);
            }
            None => scenes.push((channel.clone(), data.to_vec())),
        }
    }
}

/// The live server's latched scenes. The `foxglove` crate's channels live in its process-wide
/// default context, and the server is started once per process, before the logger, by
/// [`serve_live`]; the logger thread finds the latch here.
static LATCHED: std::sync::OnceLock<Arc<Latched>> = std::sync::OnceLock::new();

/// Re-sends a latched scene to the one client that just subscribed to it. Called on the
/// client's poll task after the subscription is in place: a scene published from then on
/// reaches the client anyway (at worst twice), and one published before is the latch's.
struct SceneOnSubscribe(Arc<Latched>);

impl foxglove::websocket::ServerListener for SceneOnSubscribe {
    fn on_subscribe(
        &self,
        client: foxglove::websocket::Client,
        channel: foxglove::websocket::ChannelView,
    ) {
        let scenes = self.0.scenes.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((c, data)) = scenes.iter().find(|(c, _)| c.id() == channel.id()) {
            let log_time = self.0.now_ns.load(std::sync::atomic::Ordering::Relaxed);
            // Lossy, like every send of the server: it never blocks this task.
            c.log_with_meta_to_sink(
                data,
                foxglove::PartialMetadata {
                    log_time: Some(log_time),
                },
                client.sink_id(),
            );
        }
    }
}

/// Shows the `foxglove` crate's errors (its `tracing` events) on stderr, a refused handshake
/// with what it means; the SDK's other events stay silent.
struct LiveNotices;

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for LiveNotices {
    fn on_event(&self, event: &tracing::Event<'_>, _: tracing_subscriber::layer::Context<'_, S>) {
        struct Message<'a>(&'a mut String);
        impl tracing::field::Visit for Message<'_> {
            fn record_debug(&mut self, f: &tracing::field::Field, v: &dyn std::fmt::Debug) {
                use std::fmt::Write;
                if f.name() == "message" {
                    let _ = write!(self.0, "{v:?}");
                }
            }
        }
        let mut text = String::new();
        event.record(&mut Message(&mut text));
        if text.contains("handshake failed") {
            eprintln!("live: {text}: {REFUSED}");
        } else {
            eprintln!("live: {text}");
        }
    }
}

/// Messages queued per live client, data and control alike.
const LIVE_BACKLOG: usize = 8192;

/// Start the Foxglove WebSocket server on 127.0.0.1:`port` (0: any free port); the port it
/// listens on. A client that subscribes to a scene after it was published gets it again.
pub fn serve_live(port: u16) -> Result<u16> {
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::{Layer, filter::Targets};
    // Another subscriber already set (a host process) keeps its own.
    let _ = tracing::subscriber::set_global_default(tracing_subscriber::registry().with(
        LiveNotices.with_filter(Targets::new().with_target("foxglove", tracing::Level::ERROR)),
    ));
    let latched = LATCHED.get_or_init(Default::default).clone();
    // A client that stalls (a loaded machine) is dropped once its control queue fills; a
    // deeper queue than the default 1 024 rides out a stall of several seconds.
    let server = foxglove::WebSocketServer::new()
        .name("hexapodd")
        .message_backlog_size(LIVE_BACKLOG)
        .bind("127.0.0.1", port)
        .listener(Arc::new(SceneOnSubscribe(latched)))
        .start_blocking()
        .map_err(|e| anyhow::anyhow!("--live: cannot serve on 127.0.0.1:{port}: {e}"))?;
    // The handle may go: the server runs until the process ends.
    Ok(server.port())
}

fn write_log(
    out: BufWriter<File>,
    rx: Receiver<Record>,
    free_images: SyncSender<Box<ImageFrame>>,
    path: String,
    robot: Robot,
    live: bool,
) -> Result<u64> {
    let err = |e: mcap::McapError| anyhow::anyhow!("{path}: writing the log: {e}");
    let options = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .profile("")
        .library("hexapodd");
    let mut w = options.create(out).map_err(err)?;
    let meta = BTreeMap::new();
    // Per MCAP channel id, its twin on the live server.
    let mut twins: Vec<Option<std::sync::Arc<foxglove::RawChannel>>> = Vec::new();
    let mut channel_with = |name: &str,
                            schema_encoding: &str,
                            schema: &[u8],
                            message_encoding: &str,
                            topic: &str|
     -> Result<u16> {
        let sid = w.add_schema(name, schema_encoding, schema).map_err(err)?;
        let id = w
            .add_channel(sid, topic, message_encoding, &meta)
            .map_err(err)?;
        if live {
            let twin = foxglove::ChannelBuilder::new(topic)
                .message_encoding(message_encoding)
                .schema(foxglove::Schema::new(
                    name,
                    schema_encoding,
                    schema.to_vec(),
                ))
                .build_raw()
                .map_err(|e| anyhow::anyhow!("--live: channel {topic}: {e}"))?;
            let k = id as usize;
            if twins.len() <= k {
                twins.resize(k + 1, None);
            }
            twins[k] = Some(twin);
        }
        Ok(id)
    };
    let mut proto = |topic: &str, s: Option<foxglove::Schema>, enc: String| -> Result<u16> {
        let s = s.ok_or_else(|| anyhow::anyhow!("{topic}: the message type has no schema"))?;
        channel_with(&s.name, &s.encoding, &s.data, &enc, topic)
    };
    let scene_course = proto(
        "/scene/course",
        foxglove::messages::SceneUpdate::get_schema(),
        foxglove::messages::SceneUpdate::get_message_encoding(),
    )?;
    let scene_robot = proto(
        "/scene/robot",
        foxglove::messages::SceneUpdate::get_schema(),
        foxglove::messages::SceneUpdate::get_message_encoding(),
    )?;
    let camera = proto(
        "/camera/image",
        foxglove::messages::CompressedImage::get_schema(),
        foxglove::messages::CompressedImage::get_message_encoding(),
    )?;
    let annotations = proto(
        "/camera/annotations",
        foxglove::messages::ImageAnnotations::get_schema(),
        foxglove::messages::ImageAnnotations::get_message_encoding(),
    )?;
    let log_lines = proto(
        "/log",
        foxglove::messages::Log::get_schema(),
        foxglove::messages::Log::get_message_encoding(),
    )?;
    let mut channel = |name: &str, schema: &str, topic: &str| -> Result<u16> {
        channel_with(name, "jsonschema", schema.as_bytes(), "json", topic)
    };
    let schema = |s: schemars::Schema| serde_json::to_string(&s).unwrap_or_default();
    let tf = channel("foxglove.FrameTransform", FRAME_TRANSFORM_SCHEMA, "/tf")?;
    let tf_legs = channel(
        "foxglove.FrameTransforms",
        &frame_transforms_schema(),
        "/tf/legs",
    )?;
    let mut legs_json = String::with_capacity(8192);
    let truth = channel(
        "hexapod.Truth",
        &schema(schemars::schema_for!(Truth)),
        "/sim/truth",
    )?;
    let gait = channel(
        "hexapod.GaitRecord",
        &schema(schemars::schema_for!(GaitRecord)),
        "/gait/command",
    )?;
    let vision = channel(
        "hexapod.VisionRecord",
        &schema(schemars::schema_for!(VisionRecord)),
        "/vision/goals",
    )?;
    let mission = channel(
        "hexapod.MissionRecord",
        &schema(schemars::schema_for!(MissionRecord)),
        "/mission/status",
    )?;
    let config = channel(
        "hexapod.RunConfig",
        &schema(schemars::schema_for!(RunConfig)),
        "/run/config",
    )?;
    let targets = channel(
        "hexapod.TargetsRecord",
        &schema(schemars::schema_for!(TargetsRecord)),
        "/joints/targets",
    )?;
    let input = channel(
        "hexapod.ControllerInput",
        &schema(schemars::schema_for!(ControllerInput)),
        "/controller/input",
    )?;
    let estimate = channel(
        "hexapod.EstimateRecord",
        &schema(schemars::schema_for!(EstimateRecord)),
        "/mission/estimate",
    )?;
    let mut seq = 0u32;
    let mut written = 0u64;
    let latched = LATCHED.get().filter(|_| live);
    let mut put = |w: &mut mcap::Writer<BufWriter<File>>, ch: u16, t: f64, data: &[u8]| {
        seq = seq.wrapping_add(1);
        written += 1;
        if let Some(Some(twin)) = twins.get(ch as usize) {
            if let Some(l) = latched {
                // Kept before it is sent, so a client subscribing meanwhile gets it either way.
                if ch == scene_course || ch == scene_robot {
                    l.keep(twin, data);
                }
                l.now_ns
                    .fetch_max(ns(t), std::sync::atomic::Ordering::Relaxed);
            }
            twin.log_with_meta(
                data,
                foxglove::PartialMetadata {
                    log_time: Some(ns(t)),
                },
            );
        }
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: seq,
                log_time: ns(t),
                publish_time: ns(t),
            },
            data,
        )
    };
    let mut buf = Vec::with_capacity(1 << 16);
    let mut jpeg = Vec::with_capacity(1 << 16);
    let mut course: Option<Arc<Course>> = None;
    fn encoded<'a>(m: &impl Encode, buf: &'a mut Vec<u8>) -> &'a [u8] {
        buf.clear();
        // Into a Vec, protobuf encoding cannot run out of room.
        let _ = m.encode(buf);
        buf
    }
    put(
        &mut w,
        scene_robot,
        0.0,
        // The camera the controller assumes: the seed's, fitted to its floor calibration.
        encoded(
            &crate::scene::robot_scene(&robot, crate::run::sim_camera().ok().as_ref()),
            &mut buf,
        ),
    )
    .map_err(err)?;
    // Drain in bursts and nap when empty, rather than parking on the channel: a parked
    // receiver makes every send from the loop a wake-up (a system call and a context switch),
    // which at a few thousand records per second costs the loop more than the logging does.
    loop {
        let r = match rx.try_recv() {
            Ok(r) => r,
            Err(std::sync::mpsc::TryRecvError::Empty) => {
                std::thread::sleep(std::time::Duration::from_micros(500));
                continue;
            }
            Err(std::sync::mpsc::TryRecvError::Disconnected) => break,
        };
        let res = match r {
            Record::Config(c) => put(
                &mut w,
                config,
                0.0,
                &serde_json::to_vec(&c).unwrap_or_default(),
            ),
            Record::Input(i) => put(
                &mut w,
                input,
                i.time_s,
                &serde_json::to_vec(&i).unwrap_or_default(),
            ),
            Record::Truth(t) => {
                let pose = hexapod_kinematics::BodyPose::new(
                    hexapod_kinematics::nalgebra::Vector3::from(t.position),
                    t.rpy[2],
                    t.rpy[1],
                    t.rpy[0],
                );
                let q = hexapod_kinematics::nalgebra::UnitQuaternion::from_rotation_matrix(
                    &pose.rotation(),
                );
                let tfm = serde_json::json!({
                    "timestamp": {"sec": (t.time_s.floor().max(0.0)) as u64, "nsec": ((t.time_s.fract().max(0.0)) * 1e9) as u64},
                    "parent_frame_id": "world",
                    "child_frame_id": "body",
                    "translation": {"x": t.position[0], "y": t.position[1], "z": t.position[2]},
                    "rotation": {"x": q.i, "y": q.j, "z": q.k, "w": q.w},
                });
                leg_transforms(&robot, &t.joints, t.time_s, &mut legs_json);
                put(&mut w, tf, t.time_s, tfm.to_string().as_bytes())
                    .and_then(|_| put(&mut w, tf_legs, t.time_s, legs_json.as_bytes()))
                    .and_then(|_| {
                        put(
                            &mut w,
                            truth,
                            t.time_s,
                            &serde_json::to_vec(&t).unwrap_or_default(),
                        )
                    })
            }
            Record::Targets(t) => {
                leg_transforms(&robot, &t.joints, t.time_s, &mut legs_json);
                put(&mut w, tf_legs, t.time_s, legs_json.as_bytes()).and_then(|_| {
                    put(
                        &mut w,
                        targets,
                        t.time_s,
                        &serde_json::to_vec(&t).unwrap_or_default(),
                    )
                })
            }
            Record::Gait(g) => put(
                &mut w,
                gait,
                g.time_s,
                &serde_json::to_vec(&g).unwrap_or_default(),
            ),
            Record::Vision(v) => put(
                &mut w,
                vision,
                v.time_s,
                &serde_json::to_vec(&v).unwrap_or_default(),
            )
            .and_then(|_| {
                let a = crate::scene::goal_annotations(
                    v.time_s,
                    &v.image_px[..v.count.min(MAX_GOALS)],
                    v.crossroad,
                );
                put(&mut w, annotations, v.time_s, encoded(&a, &mut buf))
            }),
            Record::Mission(m) => put(
                &mut w,
                mission,
                m.time_s,
                &serde_json::to_vec(&m).unwrap_or_default(),
            )
            .and_then(|_| {
                let (text, warn) = describe_mission(&m, course.as_deref());
                let line = crate::scene::log_line(m.time_s, text, warn);
                put(&mut w, log_lines, m.time_s, encoded(&line, &mut buf))
            }),
            Record::Estimate(e) => put(
                &mut w,
                estimate,
                e.time_s,
                &serde_json::to_vec(&e).unwrap_or_default(),
            ),
            Record::Scene(c) => {
                let scene = crate::scene::course_scene(&c);
                course = Some(c);
                put(&mut w, scene_course, 0.0, encoded(&scene, &mut buf))
            }
            Record::Image(frame) => {
                let res = match crate::scene::camera_image(&frame, &mut jpeg) {
                    Some(img) => put(&mut w, camera, frame.time_s, encoded(&img, &mut buf)),
                    // A frame of inconsistent size is not an image to log (counted nowhere
                    // else: the detector reports such frames as errors).
                    None => Ok(()),
                };
                // Back to the pool (it has room: the pool's frames are all there is).
                let _ = free_images.try_send(frame);
                res
            }
        };
        res.map_err(err)?;
    }
    w.finish().map_err(err)?;
    Ok(written)
}

/// A mission record as a log line: what the mission is doing, by goal and edge name.
fn describe_mission(m: &MissionRecord, course: Option<&Course>) -> (String, bool) {
    match m.state {
        1 => ("mission finished: every goal reached".into(), false),
        2 => ("mission stopped".into(), true),
        _ => {
            let edge = match (m.edge, course) {
                (Some(e), Some(c)) => c
                    .edges
                    .get(e)
                    .map(|e| format!("edge {}", e.name))
                    .unwrap_or_else(|| format!("edge #{e}")),
                (Some(e), None) => format!("edge #{e}"),
                (None, _) => "no edge".into(),
            };
            let goal = m.goal.map_or("-".into(), |g| (g + 1).to_string());
            let cmd = m.command.map_or("-".into(), |c| (c + 1).to_string());
            (format!("goal {goal}: {edge}, command {cmd}"), false)
        }
    }
}
