//! The `hexapodd` binary as a user runs it.

use std::process::Command;

fn hexapodd(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hexapodd"))
        .args(args)
        .output()
        .expect("run hexapodd")
}

/// The small test course, for short missions.
const TEST_COURSE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/config/test_course.toml");

/// A fresh scratch directory for one test.
fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn help_describes_the_commands() {
    let out = hexapodd(&["--help"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("--robot"));
    assert!(text.contains("pose"));
}

#[test]
fn default_command_prints_the_standing_pose() {
    let out = hexapodd(&[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    for leg in ["L1", "L2", "L3", "R1", "R2", "R3"] {
        let line = text
            .lines()
            .find(|l| l.starts_with(leg))
            .unwrap_or_else(|| panic!("no line for {leg}:\n{text}"));
        // Three angles and six coordinates; the feet are on the floor (world z = 0) and
        // 0.15 m below the body.
        let nums: Vec<f64> = line
            .split([' ', '(', ')', ','])
            .filter_map(|t| t.parse().ok())
            .collect();
        assert_eq!(nums.len(), 9, "{line}");
        assert!((nums[5] + 0.15).abs() < 1e-4, "{line}");
        assert!(nums[8].abs() < 1e-4, "{line}");
    }
    assert!(text.contains("stability margin"));
}

#[test]
fn urdf_command_prints_the_robot() {
    let out = hexapodd(&["urdf"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.starts_with("<?xml"));
    assert_eq!(text.matches("type=\"revolute\"").count(), 18);
    assert_eq!(text.matches("<link name=").count(), 19);
}

#[test]
fn sim_runs_on_the_rapier_model() {
    let dir = scratch("hexapodd-rapier");
    let summary = dir.join("summary.json");
    let out = hexapodd(&[
        "--sim",
        "--model",
        "rapier",
        "--course",
        TEST_COURSE,
        "--goals",
        "1",
        "--duration",
        "3",
        "--log",
        "none",
        "--quiet",
        "--summary",
        summary.to_str().unwrap(),
    ]);
    // Three seconds do not reach the goal: the run ends on the duration, with a summary.
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert!(s["distance_m"].as_f64().unwrap() > 0.1, "{s}\n{out:?}");
    assert!((s["sim_time_s"].as_f64().unwrap() - 3.0).abs() < 0.05);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn config_command_round_trips() {
    let out = hexapodd(&["config"]);
    assert!(out.status.success());
    let dir = scratch("hexapodd-cli");
    let path = dir.join("robot.toml");
    std::fs::write(&path, &out.stdout).unwrap();
    let again = hexapodd(&["--robot", path.to_str().unwrap()]);
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    assert_eq!(again.stdout, hexapodd(&[]).stdout);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_robot_file_exits_non_zero_with_one_line() {
    let dir = scratch("hexapodd-bad");
    let path = dir.join("robot.toml");
    let text = hexapod_kinematics::DEFAULT_ROBOT_TOML.replacen(
        "mass_kg = 0.84121130",
        "mass_kg = -1.0",
        1,
    );
    std::fs::write(&path, text).unwrap();
    let out = hexapodd(&["--robot", path.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("robot.toml") && err.contains("body.mass_kg"),
        "{err}"
    );
    let out = hexapodd(&["--robot", "/nonexistent.toml"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent.toml"));
    std::fs::remove_dir_all(&dir).ok();
}

/// A 176 × 143 frame of white floor with a vertical black tape from top to bottom.
fn tape_frame(path: &std::path::Path) {
    let (w, h) = (176u32, 143u32);
    let mut rgb = Vec::with_capacity((3 * w * h) as usize);
    for _y in 0..h {
        for x in 0..w {
            let v = if (80..92).contains(&x) { 28 } else { 225 };
            rgb.extend([v, v, v]);
        }
    }
    hexapod_vision::io::save_png(path, w, h, &rgb).unwrap();
}

#[test]
fn vision_prints_goal_points_and_writes_overlays() {
    let dir = scratch("hexapodd-vision");
    let frame = dir.join("tape.png");
    tape_frame(&frame);
    let blank = dir.join("blank.ppm");
    std::fs::write(
        &blank,
        [b"P6\n4 4\n255\n".as_slice(), &[200u8; 48]].concat(),
    )
    .unwrap();
    let overlays = dir.join("overlays");
    let out = hexapodd(&[
        "vision",
        frame.to_str().unwrap(),
        blank.to_str().unwrap(),
        "--overlay",
        overlays.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("tape.png: 176×143 px, processed 88×72: 2 goals"),
        "{text}"
    );
    assert!(
        text.contains("blank.ppm: 4×4 px, processed 2×2: no line"),
        "{text}"
    );
    // Two goal lines, at the top and the bottom, on the tape's centre column (85.5 px).
    let goals: Vec<&str> = text.lines().filter(|l| l.contains("goal (")).collect();
    assert_eq!(goals.len(), 2, "{text}");
    for g in goals {
        let x: f64 = g
            .split('(')
            .nth(1)
            .unwrap()
            .split(',')
            .next()
            .unwrap()
            .trim()
            .parse()
            .unwrap();
        assert!((x - 85.5).abs() < 2.0, "{g}");
        assert!(g.contains("floor ("), "{g}");
    }
    assert!(overlays.join("tape.overlay.png").exists());
    assert!(overlays.join("blank.overlay.png").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn vision_reports_a_bad_file_in_one_line() {
    let dir = scratch("hexapodd-vision-bad");
    let junk = dir.join("junk.png");
    std::fs::write(&junk, b"not an image at all").unwrap();
    for path in [junk.to_str().unwrap(), "/nonexistent/frame.png"] {
        let out = hexapodd(&["vision", path]);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(path), "{err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn sim_mission_on_the_test_course_reaches_its_goal_and_writes_the_summary() {
    let dir = scratch("hexapodd-sim");
    let summary = dir.join("summary.json");
    let course = TEST_COURSE;
    // The 2 ms step keeps the test short in a debug build; the App. G tests cover it.
    let out = hexapodd(&[
        "--sim",
        "--course",
        course,
        "--goals",
        "1",
        "--duration",
        "90",
        "--dt",
        "0.002",
        "--quiet",
        "--log",
        "none",
        "--summary",
        summary.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("mission finished"), "{stdout}");
    let text = std::fs::read_to_string(&summary).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for key in [
        "goals_reached",
        "goals_total",
        "distance_m",
        "sim_time_s",
        "wall_time_s",
        "real_time_factor",
        "tape_distance_mean_m",
        "tape_distance_max_m",
        "zmp_margin_min_m",
        "deadline_misses",
        "log_path",
    ] {
        assert!(v.get(key).is_some(), "summary lacks {key}: {text}");
    }
    assert_eq!(v["goals_reached"], 1);
    // Where the wall time went: each part timed, and together within the run's wall time.
    let p = &v["profile"];
    let timed: f64 = [
        "dynamics_s",
        "render_s",
        "vision_s",
        "controller_s",
        "logging_s",
    ]
    .iter()
    .map(|k| {
        let t = p[k].as_f64().unwrap();
        assert!(t > 0.0, "{k}: {text}");
        t
    })
    .sum();
    assert!(timed <= v["wall_time_s"].as_f64().unwrap(), "{text}");
    assert!(v["tape_distance_mean_m"].as_f64().unwrap() < 0.03, "{text}");
    // The robot walked the 1.99 m edge.
    assert!(v["distance_m"].as_f64().unwrap() > 1.5, "{text}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The main job, as the README runs it: the seed's course, robot, gait and goal list.
#[test]
fn the_main_job_reaches_every_goal_of_the_seed_course() {
    let dir = scratch("hexapodd-main-job");
    let summary = dir.join("summary.json");
    let out = hexapodd(&[
        "--sim",
        "--quiet",
        "--log",
        "none",
        "--summary",
        summary.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    let text = std::fs::read_to_string(&summary).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    // Judged by the simulator's ground truth: every goal claimed is truly reached.
    assert_eq!(v["goals_reached"], 4, "{text}");
    assert_eq!(v["goals_claimed"], 4, "{text}");
    assert_eq!(v["false_arrivals"], 0, "{text}");
    assert_eq!(v["goals_total"], 4, "{text}");
    for g in v["goals"].as_array().unwrap() {
        let (d, r) = (
            g["claimed_distance_m"].as_f64().unwrap(),
            g["capture_radius_m"].as_f64().unwrap(),
        );
        assert!(d <= r, "goal {} claimed {d} m from it: {text}", g["goal"]);
    }
    assert!(v["tape_distance_mean_m"].as_f64().unwrap() < 0.03, "{text}");
    // Never a negative ZMP margin for longer than 50 ms (at the 50 Hz control rate).
    assert!(
        v["zmp_negative_longest_s"].as_f64().unwrap() <= 0.05,
        "{text}"
    );
    assert_eq!(v["deadline_misses"], 0, "{text}");
    // The seed's route lengths (§14.4.2: 20.4 m to node 8, then on to 15, 11 and 16) are
    // 43.9 m node to node; the body walks a little more (turns on the plates, searches).
    let d = v["distance_m"].as_f64().unwrap();
    assert!((43.9..60.0).contains(&d), "{text}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn sim_with_an_unknown_goal_fails_in_one_line() {
    let out = hexapodd(&["--sim", "--goals", "99", "--quiet", "--log", "none"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("99"), "{err}");
}

#[test]
fn sim_logs_are_byte_identical_across_runs() {
    let dir = scratch("hexapodd-log");
    let course = TEST_COURSE;
    let mut logs = Vec::new();
    for k in 0..2 {
        let log = dir.join(format!("run{k}.mcap"));
        let out = hexapodd(&[
            "--sim",
            "--course",
            course,
            "--goals",
            "1",
            "--duration",
            "6",
            "--dt",
            "0.002",
            "--quiet",
            "--log",
            log.to_str().unwrap(),
        ]);
        // A 6 s run ends on the time limit (non-zero), with the log written.
        assert!(String::from_utf8_lossy(&out.stdout).contains("log:"));
        logs.push(std::fs::read(&log).unwrap());
    }
    assert!(logs[0].len() > 10_000);
    assert!(logs[0] == logs[1], "the two logs differ");
    // MCAP magic at both ends: the file was finished.
    assert_eq!(&logs[0][..8], b"\x89MCAP0\r\n");
    assert_eq!(&logs[0][logs[0].len() - 8..], b"\x89MCAP0\r\n");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_log_carries_every_leg_frame_under_the_urdf_link_names() {
    use hexapod_kinematics::nalgebra::{Point3, Quaternion, Translation3, UnitQuaternion};
    type Iso = hexapod_kinematics::nalgebra::Isometry3<f64>;
    let dir = scratch("hexapodd-tf");
    let log = dir.join("run.mcap");
    let out = hexapodd(&[
        "--sim",
        "--course",
        TEST_COURSE,
        "--goals",
        "1",
        "--duration",
        "4",
        "--dt",
        "0.002",
        "--quiet",
        "--log",
        log.to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("log:"));
    let urdf = String::from_utf8(hexapodd(&["urdf"]).stdout).unwrap();
    let bytes = std::fs::read(&log).unwrap();
    let iso = |t: &serde_json::Value| {
        let (p, r) = (&t["translation"], &t["rotation"]);
        let f = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap();
        Iso::from_parts(
            Translation3::new(f(p, "x"), f(p, "y"), f(p, "z")),
            UnitQuaternion::from_quaternion(Quaternion::new(
                f(r, "w"),
                f(r, "x"),
                f(r, "y"),
                f(r, "z"),
            )),
        )
    };
    let (mut body, mut checked) = (None, 0);
    let robot = hexapod_kinematics::Robot::seed();
    let foot = robot.legs()[0].foot_in_tibia();
    let mut contact = [false; 6];
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.message_encoding != "json" {
            continue;
        }
        let doc: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        match m.channel.topic.as_str() {
            "/tf" => body = Some(iso(&doc)),
            "/sim/truth" => {
                for (k, c) in doc["in_contact"].as_array().unwrap().iter().enumerate() {
                    contact[k] = c.as_bool().unwrap();
                }
            }
            "/tf/legs" => {
                let tfs = doc["transforms"].as_array().unwrap();
                assert_eq!(tfs.len(), 18);
                let mut frames = std::collections::HashMap::new();
                frames.insert("body".to_owned(), body.expect("/tf first"));
                for t in tfs {
                    let (parent, child) = (
                        t["parent_frame_id"].as_str().unwrap(),
                        t["child_frame_id"].as_str().unwrap().to_owned(),
                    );
                    assert!(
                        urdf.contains(&format!(r#"<link name="{child}">"#)),
                        "{child}"
                    );
                    let world = frames[parent] * iso(t);
                    frames.insert(child, world);
                }
                // The chain puts the feet that touch the ground on the floor (the thesis
                // model's contact sinks them by millimetres at most).
                for (k, leg) in ["L1", "L2", "L3", "R1", "R2", "R3"].iter().enumerate() {
                    let p = frames[&format!("{leg}_tibia")] * Point3::from(foot);
                    if contact[k] {
                        assert!(p.z.abs() < 0.005, "{leg} foot at z = {} m", p.z);
                        checked += 1;
                    }
                }
            }
            _ => {}
        }
    }
    // 4 s at 50 Hz, three feet or more down on every tick.
    assert!(checked >= 600, "{checked} feet checked");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn serial_walks_the_robot_against_the_ssc32_emulator() {
    let emu = hexapod_driver::emulator::spawn().unwrap();
    let out = hexapodd(&[
        "--serial",
        &emu.path,
        "--walk",
        "0.04,0,0",
        "--duration",
        "2",
        "--quiet",
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("SSC32-V2.50USB") && stdout.contains("jitter"),
        "{stdout}"
    );
    eprintln!("{stdout}");
    let freed = servos_freed(&emu);
    let b = emu.board.lock().unwrap();
    assert!(b.malformed.is_empty(), "{:?}", b.malformed);
    // 2 s at 50 Hz, plus the timed soft start and stand-down moves.
    assert!(b.frames.len() >= 80, "{} frames", b.frames.len());
    for (moves, _) in &b.frames {
        assert!(moves.iter().all(|&(_, pw)| (800..=2200).contains(&pw)));
    }
    // The walk moved the servos, and the stand-down freed all 18 of them.
    assert!(b.frames.iter().filter(|(m, _)| !m.is_empty()).count() > 50);
    assert_eq!(freed.len(), 18, "{freed:?}");
}

/// The channels the emulated board has seen freed, once all 18 are or after 2 s: the emulator
/// reads the pseudo-terminal on its own thread and may not yet have taken in the last bytes
/// the process wrote before it exited (the stand-down's frees).
fn servos_freed(emu: &hexapod_driver::emulator::Emulator) -> Vec<u8> {
    let freed = || {
        let mut f = emu.board.lock().unwrap().freed.clone();
        f.sort_unstable();
        f.dedup();
        f
    };
    for _ in 0..100 {
        if freed().len() == 18 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    freed()
}

#[test]
fn rt_asks_for_real_time_scheduling_and_never_fails_for_it() {
    let emu = hexapod_driver::emulator::spawn().unwrap();
    let out = hexapodd(&[
        "--serial",
        &emu.path,
        "--walk",
        "0.04,0,0",
        "--duration",
        "1",
        "--quiet",
        "--rt",
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Granted (root) or refused with a warning: either way the run says which, and ran.
    assert!(
        stdout.contains("real-time: SCHED_FIFO priority 50")
            || stdout.contains("warning: real-time: no SCHED_FIFO"),
        "{stdout}"
    );
    assert!(stdout.contains("jitter"), "{stdout}");
}

#[test]
fn serial_logs_the_joint_targets_and_leg_frames() {
    let emu = hexapod_driver::emulator::spawn().unwrap();
    let dir = scratch("hexapodd-serial-log");
    let log = dir.join("robot.mcap");
    let out = hexapodd(&[
        "--serial",
        &emu.path,
        "--walk",
        "0.04,0,0",
        "--duration",
        "1",
        "--quiet",
        "--log",
        log.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("(0 records dropped)"), "{stdout}");
    let bytes = std::fs::read(&log).unwrap();
    let (mut targets, mut legs, mut scenes) = (0, 0, 0);
    let mut last = None;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        match m.channel.topic.as_str() {
            "/joints/targets" => {
                targets += 1;
                let doc: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
                last = Some(doc["joints"].clone());
            }
            "/tf/legs" => legs += 1,
            "/scene/robot" => scenes += 1,
            t => panic!("unexpected topic {t}"),
        }
    }
    assert_eq!(scenes, 1, "the robot's scene, once");
    // 1 s at 50 Hz, one record per frame sent (fewer if a loaded machine misses deadlines),
    // and the leg frames with each.
    assert!((25..=55).contains(&targets), "{targets} targets");
    assert_eq!(legs, targets);
    let last = last.unwrap();
    let legs_logged = last.as_array().unwrap();
    assert_eq!(legs_logged.len(), 6);
    assert!(legs_logged.iter().all(|l| l.as_array().unwrap().len() == 3));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn serial_faults_end_in_one_line() {
    use hexapod_driver::emulator::Mode;
    // A board that does not answer.
    let emu = hexapod_driver::emulator::spawn().unwrap();
    *emu.mode.lock().unwrap() = Mode::Silent;
    let out = hexapodd(&["--serial", &emu.path, "--quiet"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("VER") && err.contains(&emu.path), "{err}");
    // A port that does not exist.
    let out = hexapodd(&["--serial", "/dev/nonexistent-ssc32", "--quiet"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/dev/nonexistent-ssc32"));
    // Unplugged while walking: the link is retried, then the run stops with a reason.
    let emu = hexapod_driver::emulator::spawn().unwrap();
    let mode = emu.mode.clone();
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_hexapodd"))
        .args([
            "--serial",
            &emu.path,
            "--walk",
            "0.04,0,0",
            "--duration",
            "20",
            "--reconnect",
            "0.5",
            "--quiet",
        ])
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_secs(3));
    *mode.lock().unwrap() = Mode::Unplugged;
    let out = child.wait_with_output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("link stayed down"), "{err}");
}

#[test]
fn calibrate_moves_one_servo_and_saves_the_result() {
    use std::io::Write;
    let emu = hexapod_driver::emulator::spawn().unwrap();
    let dir = scratch("hexapodd-cal");
    let out = dir.join("servos.toml");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_hexapodd"))
        .args([
            "--serial",
            &emu.path,
            "calibrate",
            "--out",
            out.to_str().unwrap(),
        ])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // L1 coxa: +20 µs and reversed; L1 femur: −50 µs; save.
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"+\n+\nr\nn\n--\nbogus\ns\n")
        .unwrap();
    let res = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&res.stdout);
    assert!(
        res.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&res.stderr)
    );
    assert!(stdout.contains("unknown command"), "{stdout}");
    let saved =
        hexapod_driver::ServoConfig::parse(&std::fs::read_to_string(&out).unwrap(), "saved")
            .unwrap();
    let l1 = saved.leg(hexapod_kinematics::LegId::L1);
    assert_eq!(l1.center_us[0], 1520.0);
    assert_eq!(l1.direction[0], -1);
    assert_eq!(l1.center_us[1], 1450.0);
    // The board saw the coxa at its new centre (the emulator's reader thread may still be
    // parsing the last bytes the process wrote before it exited: wait for it, up to 10 s).
    let seen = |b: &hexapod_driver::emulator::Board| {
        b.frames
            .iter()
            .any(|(m, _)| m.contains(&(l1.channels[0], 1520)))
    };
    for _ in 0..1000 {
        if seen(&emu.board.lock().unwrap()) {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let b = emu.board.lock().unwrap();
    assert!(b.malformed.is_empty(), "{:?}", b.malformed);
    assert!(seen(&b));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn serial_runs_the_mission_on_camera_frames_from_a_directory() {
    let emu = hexapod_driver::emulator::spawn().unwrap();
    let dir = scratch("hexapodd-frames");
    for i in 0..3 {
        tape_frame(&dir.join(format!("f{i}.png")));
    }
    let course = TEST_COURSE;
    let out = hexapodd(&[
        "--serial",
        &emu.path,
        "--frames",
        dir.to_str().unwrap(),
        "--course",
        course,
        "--goals",
        "1",
        "--duration",
        "2",
        "--quiet",
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The camera frames reached the controller and the mission ran on them.
    assert!(stdout.contains("mission: running"), "{stdout}");
    let used: u64 = stdout
        .split("camera frames used ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    assert!(used >= 20, "{stdout}");
    eprintln!("{stdout}");
    // Grab to servo frame: the detection waits at most a control period (20 ms) for the loop.
    let p50: f64 = stdout
        .split("vision-to-servo latency: p50 ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or(f64::NAN);
    assert!(p50 > 0.0 && p50 < 100.0, "{stdout}");
    let b = emu.board.lock().unwrap();
    assert!(b.malformed.is_empty(), "{:?}", b.malformed);
    assert!(b.frames.len() >= 80, "{} frames", b.frames.len());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn ctrl_c_stands_the_robot_down_and_frees_the_servos() {
    let emu = hexapod_driver::emulator::spawn().unwrap();
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_hexapodd"))
        .args(["--serial", &emu.path, "--walk", "0.04,0,0", "--quiet"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Soft start (2 s), then walk a little.
    std::thread::sleep(std::time::Duration::from_secs(3));
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(child.id() as i32),
        nix::sys::signal::Signal::SIGINT,
    )
    .unwrap();
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("frames"), "{stdout}");
    let freed = servos_freed(&emu);
    assert_eq!(freed.len(), 18, "{freed:?}");
}

#[test]
fn replay_reproduces_a_sim_run_and_rejects_damaged_logs() {
    let dir = scratch("hexapodd-replay");
    let course = TEST_COURSE;
    let log = dir.join("run.mcap");
    hexapodd(&[
        "--sim",
        "--course",
        course,
        "--goals",
        "1",
        "--duration",
        "8",
        "--dt",
        "0.002",
        "--quiet",
        "--log",
        log.to_str().unwrap(),
    ]);
    let out = hexapodd(&["replay", log.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("replayed 400 ticks: every output matches"),
        "{stdout}"
    );
    let bytes = std::fs::read(&log).unwrap();
    // Truncated, and a garbage chunk in the middle: one clear line each, never a panic.
    let truncated = dir.join("truncated.mcap");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let mut garbled = bytes.clone();
    let mid = garbled.len() / 2;
    for b in &mut garbled[mid..mid + 64] {
        *b ^= 0x5A;
    }
    let garbage = dir.join("garbage.mcap");
    std::fs::write(&garbage, &garbled).unwrap();
    for bad in [&truncated, &garbage] {
        let out = hexapodd(&["replay", bad.to_str().unwrap()]);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(bad.to_str().unwrap()), "{err}");
    }
    // Garbage anywhere (headers, chunk lengths, compressed data, the summary): an error
    // line or, where the damage misses what replay reads, a replay, but never a crash.
    for k in 1..40 {
        let mut garbled = bytes.clone();
        let at = garbled.len() * k / 40;
        let end = (at + 16).min(garbled.len());
        for b in &mut garbled[at..end] {
            *b ^= 0xA5;
        }
        std::fs::write(&garbage, &garbled).unwrap();
        let out = hexapodd(&["replay", garbage.to_str().unwrap()]);
        assert!(
            out.status.code().is_some_and(|c| c == 0 || c == 1),
            "garbage at byte {at}: {:?} {}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
        if !out.status.success() {
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(
                err.trim_end().lines().count(),
                1,
                "garbage at byte {at}: {err}"
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn realtime_sim_reports_the_loop_period() {
    let dir = scratch("hexapodd-rt");
    let summary = dir.join("s.json");
    let course = TEST_COURSE;
    let out = hexapodd(&[
        "--sim",
        "--course",
        course,
        "--goals",
        "1",
        "--duration",
        "1",
        "--dt",
        "0.002",
        "--realtime",
        "--quiet",
        "--log",
        "none",
        "--summary",
        summary.to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("loop period jitter"));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    // The figures themselves are measured, not asserted (a debug build on a loaded machine
    // misses deadlines); they must be there and ordered.
    let p50 = v["period_p50_ms"].as_f64().unwrap();
    let p99 = v["period_p99_ms"].as_f64().unwrap();
    let max = v["period_max_ms"].as_f64().unwrap();
    assert!(p50 > 0.0 && p99 >= p50 && max >= p99, "{v}");
    assert!(v["deadline_misses"].as_u64().is_some());
    std::fs::remove_dir_all(&dir).ok();
}

const SQUARE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/config/teleop_square.txt");

/// Run a teleop script in simulation; the summary as JSON.
fn teleop_sim(name: &str, script: &str) -> serde_json::Value {
    let dir = scratch(name);
    let path = dir.join("script.txt");
    std::fs::write(&path, script).unwrap();
    let summary = dir.join("summary.json");
    // The thesis model's implicit integrator is stable to 2 ms: four times fewer steps.
    let out = hexapodd(&[
        "--sim",
        "--dt",
        "0.002",
        "--teleop-script",
        path.to_str().unwrap(),
        "--log",
        dir.join("teleop.mcap").to_str().unwrap(),
        "--summary",
        summary.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(summary).unwrap()).unwrap()
}

#[test]
fn teleop_keys_walk_a_square_and_the_robot_returns_to_its_start() {
    let s = teleop_sim("teleop-square", &std::fs::read_to_string(SQUARE).unwrap());
    let f = |k: &str| s[k].as_f64().unwrap();
    assert!(s["outcome"].as_str().unwrap().starts_with("quit"), "{s}");
    // It went somewhere: the square's sides are 8 s at 0.06 m/s.
    assert!(f("farthest_from_start_m") > 0.5, "{s}");
    assert!(f("distance_from_start_m") < 0.1, "{s}");
    // Dead reckoning of the gait commands returns too, and agrees with the simulator.
    let dr = &s["dead_reckoned_end"];
    assert!(
        dr[0].as_f64().unwrap().hypot(dr[1].as_f64().unwrap()) < 0.1,
        "{s}"
    );
    assert!(f("dead_reckoning_error_m") < 0.1, "{s}");
    assert!(f("zmp_margin_min_m") > 0.0, "{s}");
    assert!(s["halted_at_s"].is_null());
}

#[test]
fn losing_the_terminal_stops_the_robot_within_two_control_periods() {
    for (name, script, why) in [
        (
            "lost",
            "0.5 key w\n0.5 key w\n0.5 key w\n5.0 lost keyboard\n",
            "keyboard lost",
        ),
        (
            "silent",
            "0.5 key w\n0.5 key w\n0.5 key w\n5.0 silent keyboard\n",
            "keyboard silent",
        ),
        (
            "unplugged",
            "0.5 axis left_y 0.5\n5.0 lost gamepad\n",
            "gamepad lost",
        ),
    ] {
        let s = teleop_sim(&format!("teleop-{name}"), script);
        let event = name;
        let halted = s["halted_at_s"].as_f64().unwrap_or(f64::NAN);
        assert!(
            (5.0..=5.0 + 2.0 * 0.02 + 1e-9).contains(&halted),
            "{event}: {s}"
        );
        assert!(s["halt_reason"].as_str().unwrap().contains(why), "{s}");
        // From then on the joint targets do not change, and the body comes to rest.
        assert_eq!(s["joint_change_after_halt_rad"].as_f64(), Some(0.0), "{s}");
        assert!(s["drift_after_halt_m"].as_f64().unwrap() < 0.005, "{s}");
        assert!(s["farthest_from_start_m"].as_f64().unwrap() > 0.2, "{s}");
    }
}

#[test]
fn a_teleop_emergency_stop_sits_the_robot_down() {
    let s = teleop_sim("teleop-estop", "0.5 key w\n0.5 key w\n3.0 key x\n");
    assert_eq!(s["emergency_stop"].as_bool(), Some(true), "{s}");
    assert!(s["outcome"].as_str().unwrap().contains("emergency"), "{s}");
    // Lowered from the 0.15 m standing height.
    assert!(s["end_height_m"].as_f64().unwrap() < 0.1, "{s}");
}

#[test]
fn teleop_input_errors_are_one_line() {
    let dir = scratch("teleop-bad");
    let bad = dir.join("bad.txt");
    std::fs::write(&bad, "0.5 key w\n0.2 key s\n").unwrap();
    let out = hexapodd(&["--sim", "--teleop-script", bad.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("bad.txt:2: time 0.2 s is before"), "{err}");
    // Live teleop needs a terminal.
    let out = Command::new(env!("CARGO_BIN_EXE_hexapodd"))
        .args(["--sim", "--teleop"])
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not a terminal"), "{err}");
}

#[test]
fn serial_teleop_drives_the_board_and_an_emergency_stop_frees_the_servos() {
    let emu = hexapod_driver::emulator::spawn().unwrap();
    let dir = scratch("teleop-serial");
    let script = dir.join("script.txt");
    std::fs::write(&script, "0.2 key w\n0.2 key w\n1.5 key r\n2.5 key x\n").unwrap();
    let out = hexapodd(&[
        "--serial",
        &emu.path,
        "--teleop-script",
        script.to_str().unwrap(),
        "--quiet",
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The stop is taken at the first control tick at or after the scripted 2.5 s.
    let at: f64 = stdout
        .split("teleop: emergency stop at ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or(f64::NAN);
    assert!((2.5..2.8).contains(&at), "{stdout}");
    let freed = servos_freed(&emu);
    let b = emu.board.lock().unwrap();
    assert!(b.malformed.is_empty(), "{:?}", b.malformed);
    // It walked (the servos moved every frame), then every servo was freed.
    assert!(b.frames.iter().filter(|(m, _)| !m.is_empty()).count() > 60);
    assert_eq!(freed.len(), 18, "{freed:?}");
}

#[test]
fn live_teleop_reads_keys_from_a_terminal_and_stops_when_it_hangs_up() {
    use std::io::{Read, Write};
    let pty = nix::pty::openpty(None, None).unwrap();
    // The child must not inherit the master: closing ours is the hang-up.
    use nix::fcntl::{FcntlArg, FdFlag, fcntl};
    fcntl(&pty.master, FcntlArg::F_SETFD(FdFlag::FD_CLOEXEC)).unwrap();
    let dir = scratch("teleop-live");
    let summary = dir.join("summary.json");
    let mut child = Command::new(env!("CARGO_BIN_EXE_hexapodd"))
        .args([
            "--sim",
            "--dt",
            "0.002",
            "--teleop",
            "--log",
            "none",
            "--summary",
        ])
        .arg(&summary)
        .stdin(std::process::Stdio::from(pty.slave))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = child.stdout.take().unwrap();
    let screen = std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = stdout.read_to_end(&mut s);
        String::from_utf8_lossy(&s).into_owned()
    });
    let mut master = std::fs::File::from(pty.master);
    std::thread::sleep(std::time::Duration::from_millis(1000));
    master.write_all(b"www").unwrap();
    std::thread::sleep(std::time::Duration::from_millis(3000));
    // The terminal goes away.
    drop(master);
    let t0 = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed().as_secs() > 30 {
            let _ = child.kill();
            panic!("still running 30 s after the terminal hung up");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    let screen = screen.join().unwrap();
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(status.success(), "{err}");
    // The display showed the keys and the speed they set.
    assert!(screen.contains("emergency stop"), "no help overlay");
    assert!(screen.contains("v (+0.06, +0.00) m/s"), "{screen}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert!(s["farthest_from_start_m"].as_f64().unwrap() > 0.05, "{s}");
    // Noticed by the watchdog: the keyboard thread goes silent.
    assert!(
        s["halt_reason"].as_str().unwrap().contains("keyboard"),
        "{s}"
    );
    assert!(s["halted_at_s"].as_f64().unwrap() < 5.0, "{s}");
    assert_eq!(s["joint_change_after_halt_rad"].as_f64(), Some(0.0), "{s}");
    // Halted, then stood down after the grace time with no input source left.
    assert!(s["outcome"].as_str().unwrap().starts_with("quit"), "{s}");
    let halted = s["halted_at_s"].as_f64().unwrap();
    let ended = s["sim_time_s"].as_f64().unwrap();
    assert!(ended - halted >= 5.0 && ended - halted < 10.0, "{s}");
}

const SOAK_COURSE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/config/soak_course.toml");

/// An hour of simulated walking round the soak loop (about a minute of wall time; `.ci/run`
/// runs it once): no NaN (the run would stop with an error), no memory growth, no deadline
/// misses, the robot still on the tape and never lost.
#[test]
#[ignore = "an hour of simulated time: run with --ignored soak"]
fn soak_an_hour_of_walking_round_the_loop() {
    let dir = scratch("hexapodd-soak");
    let summary = dir.join("soak.json");
    let goals = ["1", "0"].repeat(40).join(",");
    let out = hexapodd(&[
        "--sim",
        "--course",
        SOAK_COURSE,
        "--goals",
        &goals,
        "--duration",
        "3600",
        "--dt",
        "0.002",
        "--quiet",
        "--log",
        "none",
        "--summary",
        summary.to_str().unwrap(),
    ]);
    let s: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&summary)
            .unwrap_or_else(|_| panic!("no summary: {}", String::from_utf8_lossy(&out.stderr))),
    )
    .unwrap();
    eprintln!("{s}");
    let f = |k: &str| s[k].as_f64().unwrap();
    // Walking until the time ran out (its outcome also lists the claims the truth refutes).
    assert_eq!(s["mission_end"], "time_limit", "{s}");
    assert!(f("sim_time_s") >= 3599.9, "{s}");
    // Judged by the ground truth: the loop's two goals sit on lines with no crossroad to fix
    // them, and the estimate along the tape is fixed at each corner by bend matching. 48 of 50
    // claims are true (the other two 0.23 m and 0.63 m off); before the bend's lag was allowed
    // for and the odometry learnt from its first measurement, 34 of 51.
    assert!(f("goals_claimed") >= 45.0, "{s}");
    assert!(f("goals_reached") >= 44.0, "{s}");
    assert_eq!(s["deadline_misses"], 0);
    // Still following the tape at the end: within the hour's own swing of the body about it
    // (the tracker weaves; 0.10 m at most over the hour here), not lost beside it.
    assert!(f("tape_distance_end_m") < 0.1, "{s}");
    assert!(f("tape_distance_mean_m") < 0.03, "{s}");
    let (a, b) = (f("rss_kb_at_60s"), f("rss_kb_end"));
    assert!(b <= a * 1.05 + 512.0, "memory grew from {a} kB to {b} kB");
}

#[test]
fn plot_draws_the_course_and_the_path_from_a_log() {
    let dir = scratch("hexapodd-plot");
    let log = dir.join("run.mcap");
    let png = dir.join("run.png");
    let out = hexapodd(&[
        "--sim",
        "--course",
        TEST_COURSE,
        "--goals",
        "1",
        "--dt",
        "0.002",
        "--quiet",
        "--log",
        log.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = hexapodd(&[
        "plot",
        log.to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
        "--scale",
        "100",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The mission's estimate is logged with every truth sample, and drawn beneath it.
    let said = String::from_utf8_lossy(&out.stdout);
    let count = |what: &str| -> u64 {
        let words: Vec<&str> = said.split_whitespace().collect();
        let i = words.iter().position(|w| w.starts_with(what)).unwrap();
        words[i - 1].parse().unwrap()
    };
    assert!(count("path") > 100, "{said}");
    assert_eq!(count("path"), count("estimated"), "{said}");
    let img = image::open(&png).unwrap().to_rgb8();
    // The test course's floor spans −0.2…4.3 m by −0.2…3.2 m, plus 0.2 m of margin each side.
    assert_eq!((img.width(), img.height()), (490, 380));
    let at = |x: f64, y: f64| {
        let (u, v) = (((x + 0.4) * 100.0) as u32, ((3.4 - y) * 100.0) as u32);
        img.get_pixel(u, v).0
    };
    // The chord e (y = 1.5 m), never walked: tape. The hall's white floor beside it.
    assert_eq!(at(2.0, 1.5), [20, 20, 20]);
    assert_eq!(at(2.0, 1.8), [245, 245, 240]);
    // The grey tiles in the south-east.
    assert_eq!(at(3.8, 0.9), [175, 175, 175]);
    // The walk from the start to the west tee: red path pixels along edge a.
    let red = img
        .pixels()
        .filter(|p| p.0[0] > 150 && p.0[1] < 120 && p.0[2] < 120)
        .count();
    assert!(red > 150, "{red} path pixels");
    // A log with nothing to draw, or none at all: one line.
    let out = hexapodd(&["plot", dir.join("missing.mcap").to_str().unwrap()]);
    assert!(!out.status.success());
    assert_eq!(
        String::from_utf8_lossy(&out.stderr).trim().lines().count(),
        1
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn live_serves_the_topics_over_the_foxglove_websocket_protocol() {
    use std::io::{BufRead, BufReader};
    use tungstenite::client::IntoClientRequest;
    use tungstenite::{Message, stream::MaybeTlsStream};
    let dir = scratch("hexapodd-live");
    let log = dir.join("live.mcap");
    let mut child = Command::new(env!("CARGO_BIN_EXE_hexapodd"))
        .args([
            "--sim",
            "--course",
            TEST_COURSE,
            "--goals",
            "1",
            "--dt",
            "0.002",
            "--live",
            "--live-port",
            "0",
            "--duration",
            "120",
            "--quiet",
            "--log",
        ])
        .arg(&log)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let first = lines.next().unwrap().unwrap();
    let url = first
        .strip_prefix("live: ")
        .and_then(|s| s.split_whitespace().next())
        .unwrap_or_else(|| panic!("{first}"))
        .to_owned();
    let mut request = url.as_str().into_client_request().unwrap();
    request
        .headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, _) = tungstenite::connect(request).unwrap();
    if let MaybeTlsStream::Plain(s) = ws.get_mut() {
        s.set_read_timeout(Some(std::time::Duration::from_secs(60)))
            .unwrap();
    }
    // The server advertises the log's channels, with their JSON Schemas.
    let mut truth = None;
    while truth.is_none() {
        if let Message::Text(t) = ws.read().unwrap() {
            let doc: serde_json::Value = serde_json::from_str(&t).unwrap();
            if doc["op"] == "advertise" {
                for c in doc["channels"].as_array().unwrap() {
                    if c["topic"] == "/sim/truth" {
                        assert_eq!(c["encoding"], "json");
                        assert_eq!(c["schemaEncoding"], "jsonschema");
                        truth = c["id"].as_u64();
                    }
                }
            }
        }
    }
    let sub = serde_json::json!({
        "op": "subscribe",
        "subscriptions": [{"id": 7, "channelId": truth.unwrap()}],
    });
    ws.send(Message::Text(sub.to_string().into())).unwrap();
    // Message data: opcode 1, subscription id, log time (ns), the record as logged.
    let mut got = 0;
    let mut last_t = 0u64;
    while got < 5 {
        if let Message::Binary(b) = ws.read().unwrap() {
            assert_eq!(b[0], 1);
            assert_eq!(u32::from_le_bytes(b[1..5].try_into().unwrap()), 7);
            let t = u64::from_le_bytes(b[5..13].try_into().unwrap());
            assert!(t >= last_t, "time went back");
            last_t = t;
            let doc: serde_json::Value = serde_json::from_slice(&b[13..]).unwrap();
            assert_eq!(doc["position"].as_array().unwrap().len(), 3);
            assert!((doc["time_s"].as_f64().unwrap() * 1e9 - t as f64).abs() < 2.0);
            got += 1;
        }
    }
    child.kill().unwrap();
    child.wait().unwrap();
    std::fs::remove_dir_all(&dir).ok();
}

/// A small campaign on generated courses and randomized robots: every row judged by the
/// ground truth, the same rows whatever the number of workers, a directory of another
/// campaign refused, this campaign's resumed without running anything again.
#[test]
fn a_small_campaign_is_judged_by_the_truth_reproducible_and_resumable() {
    let dir = scratch("hexapodd-campaign");
    let a = dir.join("a");
    let b = dir.join("b");
    let run = |out: &std::path::Path, jobs: &str, seed: &str| {
        hexapodd(&[
            "campaign",
            "--runs",
            "6",
            "--seed",
            seed,
            "--jobs",
            jobs,
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let out = run(&a, "2", "7");
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(
        stdout.contains("campaign seed 7: 6 runs"),
        "{stdout}\n{stderr}"
    );
    let rows = |d: &std::path::Path| {
        let mut v: Vec<serde_json::Value> = std::fs::read_to_string(d.join("runs.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        v.sort_by_key(|r| r["index"].as_u64().unwrap());
        // The machine's time and the output directory's name are no part of the result.
        for r in &mut v {
            r["wall_time_s"] = 0.0.into();
            // Where the wall time went: present, and the machine's.
            let profile = r
                .as_object_mut()
                .unwrap()
                .remove("profile")
                .expect("a row has its profile");
            assert!(profile["dynamics_s"].as_f64().unwrap() > 0.0, "{profile}");
            let cmd = r["command"]
                .as_str()
                .unwrap()
                .replace(d.to_str().unwrap(), "DIR");
            r["command"] = cmd.into();
        }
        v
    };
    let ra = rows(&a);
    assert_eq!(ra.len(), 6);
    let mut successes = 0;
    for r in &ra {
        let (claimed, reached, false_) = (
            r["goals_claimed"].as_u64().unwrap(),
            r["goals_reached"].as_u64().unwrap(),
            r["false_arrivals"].as_u64().unwrap(),
        );
        // The judge's arithmetic, and a claim without truth behind it never a success.
        assert_eq!(claimed, reached + false_, "{r}");
        let success = r["success"].as_bool().unwrap();
        assert_eq!(success, r["failure"] == "none", "{r}");
        if false_ > 0 {
            assert!(!success, "{r}");
        }
        if success {
            assert_eq!(reached, r["goals"].as_array().unwrap().len() as u64, "{r}");
        }
        successes += success as usize;
        // The command names the generated course file, which loads.
        let cmd = r["command"]
            .as_str()
            .unwrap()
            .replace("DIR", a.to_str().unwrap());
        let course = cmd.split_whitespace().nth(3).unwrap();
        let text = std::fs::read_to_string(course).unwrap_or_else(|_| panic!("{cmd}"));
        hexapod_nav::Course::parse(&text, course).unwrap();
    }
    // The floor measured on this seed (3 of 6 when it was set); a regression shows here.
    assert!(
        successes >= 3,
        "{successes} of 6 runs truly reached every goal"
    );
    assert!(a.join("summary.json").exists() && a.join("success.png").exists());
    // The same rows with one worker.
    run(&b, "1", "7");
    assert_eq!(ra, rows(&b), "the rows depend on the number of workers");
    // Another campaign into the same directory: refused, nothing lost.
    let out = run(&a, "2", "8");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("holds another campaign"), "{err}");
    assert_eq!(ra, rows(&a));
    // The same campaign again: resumed, no run repeated.
    let out = run(&a, "2", "7");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("resuming: 6 of 6 runs") || out.status.code() == Some(1),
        "{err}"
    );
    assert_eq!(ra, rows(&a));
    std::fs::remove_dir_all(&dir).ok();
}

/// `course generate` writes a course the simulator loads; the same seed, the same text; bad
/// sizes are one clear line.
#[test]
fn course_generate_writes_a_loadable_course() {
    let dir = scratch("hexapodd-course-gen");
    let p = dir.join("c.toml");
    let out = hexapodd(&[
        "course",
        "generate",
        "--seed",
        "3",
        "--out",
        p.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&p).unwrap();
    let again = hexapodd(&["course", "generate", "--seed", "3"]);
    assert_eq!(String::from_utf8_lossy(&again.stdout), text);
    hexapod_nav::Course::parse(&text, "c.toml").unwrap();
    let bad = hexapodd(&["course", "generate", "--size", "8by6"]);
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("--size: expected WxH"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Campaign runs that failed, each of a failure kind since fixed, replayed from the command
/// their row gave (the course regenerated from its seed): each now truly reaches every goal,
/// with no claim the ground truth refutes (the unclaimed ones: no such claim, finished or not).
#[test]
fn campaign_failures_since_fixed_reach_every_goal() {
    let dir = scratch("hexapodd-regressions");
    // (what failed, course seed, start, goals, world seed)
    let cases = [
        (
            "a goal on a line between two crossroads claimed 0.23 m off, and a crossroad \
             approach that followed the line onto a branch",
            "8480631642361416805",
            "9",
            "10,3,1",
            "7152955656623722592",
        ),
        (
            "a crossroad overshot by 0.13 m, the turn then onto the branch beside it",
            "6582728452256801309",
            "8",
            "3,9,4",
            "7072115919374331134",
        ),
        (
            "a blind walk that crossed the tape it was aimed down while still walking blind, \
             so that the seek after it found nothing",
            "4706094172579838764",
            "11",
            "5,10,2",
            "8097346600997048196",
        ),
        (
            "back at a crossroad for a fix, the body circled beside it; a new track along the \
             tape took the tape's heading while the body faced 160° away, and a goal was \
             claimed 1.52 m off on another branch",
            "1401752927431222054",
            "8",
            "10,9,7",
            "1675851059054267751",
        ),
        (
            "a goal 0.7 m past a bend at the tape's end, 2.8 m of dead reckoning from the last \
             fix: the bend's window would have closed beyond the goal, which was claimed \
             0.28 m past on the dead reckoning",
            "3060247866096368036",
            "5",
            "6,7,4",
            "251825363491026594",
        ),
        (
            "a blind walk that drifted 0.15 m beside its dead end and stopped on the tape \
             0.29 m past it, inside the blind arrival's tolerance: the dead end was taken for \
             reached there, and a goal 0.6 m on was claimed 0.30 m past",
            "6844770378713932666",
            "6",
            "3,0,5",
            "7148440133740345995",
        ),
        (
            "a detour past a goal on a line to the crossroad beyond it for a fix: turning back on \
             the crossroad, the body faced a neighbouring branch and the tracker took it, and a \
             goal was claimed on the wrong tape; the robot now turns back on the tape, short of \
             the crossroad, once it has seen it",
            "6329315821011567153",
            "12",
            "1,10,2",
            "5234393576841308841",
        ),
        (
            "a dead end claimed 0.18 m short, where the body turned off the tape in the line's \
             last centimetres and walked on straight beside its end; the walk onto a dead end \
             now goes to where the line's end was last seen",
            "6829008375835845462",
            "6",
            "4,1,3",
            "6416311496779115284",
        ),
    ];
    // Runs that must claim nothing the ground truth refutes, finished or not.
    let unclaimed = [
        (
            "a blind walk whose turn was 20 % short, 0.6 m beside its aim 0.4 m down the tape; \
             later the follow back along the tape found no line, and the dead end, 0.6 m off \
             by dead reckoning, is refused rather than claimed",
            "7500632845720704672",
            "6",
            "0,7,3",
            "1527422937735349299",
        ),
        (
            "back at a crossroad for a fix, the body circled beside it, turned 100° from the \
             tape while the track went on along it, and a goal was claimed 1.07 m off; the \
             body facing across the tape now ends the track, and the goal is not claimed",
            "3328496511064615443",
            "5",
            "4,2,0",
            "8333070448247688847",
        ),
        (
            "a detour to a crossroad whose approach followed the line onto a branch (the body \
             yawed 90° while the estimate turned 40°), turned back on the node, and claimed a \
             goal on a line 1.29 m off",
            "2514095963039025896",
            "2",
            "3,4,3",
            "4709093794103523814",
        ),
        (
            "the tracker cut onto a crossroad's side branch 0.4 m short of it; the estimate, \
             held at the tape's end, stayed on the node while the body walked 0.9 m on, the \
             next crossroad was taken for this one, and goals were claimed 1.18 m and 1.76 m \
             off; the estimate now goes on past the tape's end by dead reckoning, and the \
             crossroad not seen there leaves the place unconfirmed",
            "2388860171386934166",
            "9",
            "1,8,3",
            "4372163126839166196",
        ),
        (
            "a wrong branch at a crossroad, then crossroads seen 1–3 m from any near the \
             estimate, each taken for the nearest on the map, and a goal on a line claimed \
             5.09 m off; a crossroad where the map has none near the estimate, and another \
             about as near, now stops the mission, lost",
            "4309871424145485599",
            "7",
            "4,5,9",
            "196640741161369535",
        ),
    ];
    for (i, (what, course_seed, start, goals, world)) in
        cases.into_iter().chain(unclaimed).enumerate()
    {
        let must_finish = i < cases.len();
        let course = dir.join(format!("course-{course_seed}.toml"));
        let summary = dir.join(format!("summary-{course_seed}.json"));
        let out = hexapodd(&[
            "course",
            "generate",
            "--seed",
            course_seed,
            "--out",
            course.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{what}: {out:?}");
        let out = hexapodd(&[
            "--sim",
            "--course",
            course.to_str().unwrap(),
            "--start",
            start,
            "--goals",
            goals,
            "--world-seed",
            world,
            "--duration",
            "600",
            "--log",
            "none",
            "--quiet",
            "--summary",
            summary.to_str().unwrap(),
        ]);
        let text = std::fs::read_to_string(&summary).unwrap_or_default();
        let s: serde_json::Value = serde_json::from_str(&text).unwrap();
        if must_finish {
            assert!(
                out.status.success(),
                "{what}: {}\n{text}",
                String::from_utf8_lossy(&out.stdout)
            );
            assert_eq!(s["finished"], true, "{what}: {text}");
        }
        assert_eq!(s["false_arrivals"], 0, "{what}: {text}");
        for g in s["goals"].as_array().unwrap() {
            if let Some(d) = g["claimed_distance_m"].as_f64() {
                assert!(d <= g["capture_radius_m"].as_f64().unwrap(), "{what}: {g}");
            }
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Output piped into a reader that has gone (`hexapodd … | head`): the process ends quietly
/// with the status a pipe's signal gives (141), not with a panic.
#[test]
fn a_closed_stdout_ends_the_run_quietly() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_hexapodd"))
        .args(["--sim", "--duration", "20", "--log", "none"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run hexapodd");
    // Closed before the mission prints its outcome (it simulates first).
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(141), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}
