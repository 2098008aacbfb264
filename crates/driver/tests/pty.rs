//! The driver against an SSC-32 emulator on the other end of a real pseudo-terminal: the driver
//! opens the pty's slave device with `serialport` exactly as it opens `/dev/ttyUSB0`; the
//! emulator parses every byte it receives and answers queries.

use std::thread;
use std::time::Duration;

use hexapod_driver::emulator::{self, Emulator, Mode};

use hexapod_driver::protocol::LinkBudget;
use hexapod_driver::{DriverError, ReplyError, Servos, Ssc32, Ssc32Robot, open_port};
use hexapod_kinematics::{JointAngles, Robot, RobotIo};

const TIMEOUT: Duration = Duration::from_millis(40); // two 50 Hz control periods

fn board(r: &Emulator) -> Ssc32<Box<dyn serialport::SerialPort>> {
    let port = open_port(&r.path, 115200, Duration::from_millis(5)).expect("open the pty");
    Ssc32::new(port, &r.path, TIMEOUT)
}

#[test]
fn queries_round_trip() {
    let r = emulator::spawn().unwrap();
    let mut b = board(&r);
    assert_eq!(b.version().unwrap(), "SSC32-V2.50USB");
    assert!(!b.moving().unwrap());
    r.board.lock().unwrap().pulses[3] = 1730;
    let mut out = [0u16; 3];
    b.pulses(&[0, 3, 31], &mut out).unwrap();
    assert_eq!(out, [1500, 1730, 1500]);
}

#[test]
fn frames_are_well_formed_within_limits_and_omit_unchanged_servos() {
    let r = emulator::spawn().unwrap();
    let servos = Servos::default_servos();
    let (mut robot, version) = Ssc32Robot::new(board(&r), servos.clone(), None).unwrap();
    assert!(version.starts_with("SSC32"));
    let model = Robot::seed();
    let stand = model.standing_angles().unwrap();
    // A sweep that drives some joints past their limits.
    for k in 0..60 {
        let mut q: JointAngles = stand;
        q[0][0] += 0.02 * k as f64;
        q[4][2] -= 0.05 * k as f64;
        robot.command(&q).unwrap();
    }
    let (clamped, _) = robot.clamped();
    assert!(clamped > 0, "the sweep reaches the limits");
    // Let the emulator drain the pty.
    let mut tries = 0;
    while r.board.lock().unwrap().frames.len() < 60 && tries < 200 {
        thread::sleep(Duration::from_millis(5));
        tries += 1;
    }
    let b = r.board.lock().unwrap();
    assert!(b.malformed.is_empty(), "{:?}", b.malformed);
    assert_eq!(b.frames.len(), 60);
    // The first frame lists all 18 servos; later ones only the two that move (until clamped).
    assert_eq!(b.frames[0].0.len(), 18);
    assert!(b.frames[1..].iter().all(|(m, _)| m.len() <= 2));
    for (moves, time) in &b.frames {
        assert_eq!(*time, Some(20));
        for &(ch, pw) in moves {
            assert!((800..=2200).contains(&pw), "channel {ch} pulse {pw}");
        }
    }
}

#[test]
fn free_and_stop_reach_the_board() {
    let r = emulator::spawn().unwrap();
    let mut b = board(&r);
    b.free(&[0, 1, 2]).unwrap();
    b.stop(&[5]).unwrap();
    b.cancel().unwrap();
    b.move_servos(&[(7, 1600)], None).unwrap();
    thread::sleep(Duration::from_millis(50));
    let s = r.board.lock().unwrap();
    assert_eq!(s.freed, vec![0, 1, 2]);
    assert_eq!(s.stopped, vec![5]);
    assert_eq!(s.frames.last().unwrap().0, vec![(7, 1600)]);
    assert!(s.malformed.is_empty(), "{:?}", s.malformed);
}

#[test]
fn a_silent_board_times_out_within_two_periods() {
    let r = emulator::spawn().unwrap();
    *r.mode.lock().unwrap() = Mode::Silent;
    let mut b = board(&r);
    let e = b.version().unwrap_err();
    assert!(
        matches!(
            e,
            DriverError::Reply {
                source: ReplyError::Timeout { .. },
                ..
            }
        ),
        "{e}"
    );
    assert!(e.is_link_fault());
}

#[test]
fn garbage_replies_are_typed_errors() {
    let r = emulator::spawn().unwrap();
    *r.mode.lock().unwrap() = Mode::Garbage;
    let mut b = board(&r);
    let e = b.version().unwrap_err();
    assert!(
        matches!(
            e,
            DriverError::Reply {
                source: ReplyError::Garbage { .. },
                ..
            }
        ),
        "{e}"
    );
    let e = b.moving().unwrap_err();
    assert!(matches!(e, DriverError::Reply { .. }), "{e}");
    let mut out = [0u16; 2];
    let e = b.pulses(&[1, 2], &mut out).unwrap_err();
    assert!(matches!(e, DriverError::Reply { .. }), "{e}");
    assert!(e.to_string().contains(&r.path), "{e}");
}

#[test]
fn a_vanished_port_is_a_link_fault() {
    let r = emulator::spawn().unwrap();
    let mut b = board(&r);
    b.version().unwrap();
    // Unplug: the far end closes.
    *r.mode.lock().unwrap() = Mode::Unplugged;
    let mut failed = None;
    for k in 0..20 {
        if let Err(e) = b
            .move_servos(&[(0, 1500 + 10 * k)], None)
            .and_then(|_| b.version().map(|_| 0))
        {
            failed = Some(e);
            break;
        }
    }
    let e = failed.expect("the link fault is seen");
    assert!(e.is_link_fault(), "{e}");
    assert!(e.to_string().contains(&r.path));
    // Reopening a port that is gone is an Open error naming it.
    let e = open_port("/dev/nonexistent-ssc32", 115200, TIMEOUT).unwrap_err();
    assert!(
        matches!(e, DriverError::Open { .. }) && e.to_string().contains("/dev/nonexistent-ssc32")
    );
}

#[test]
fn link_budget_at_each_baud_rate() {
    // 18 servos × "#16P1500" + "T20" + CR = 148 bytes = 1480 bits.
    let rates = [(9600, false), (38400, false), (115200, true)];
    for (baud, fits) in rates {
        let b = LinkBudget::worst_case(18, baud, 50.0, Some(20));
        assert_eq!(b.bytes, 148);
        assert!((b.wire_s - 1480.0 / baud as f64).abs() < 1e-12);
        assert_eq!(b.fits(), fits, "{b}");
    }
    // The driver refuses a configuration whose frames cannot fit.
    let r = emulator::spawn().unwrap();
    let mut servos = Servos::default_servos();
    servos.config.baud = 38400;
    let e = Ssc32Robot::new(board(&r), servos, None)
        .err()
        .expect("refused");
    assert!(matches!(e, DriverError::Link(_)), "{e}");
    assert!(e.to_string().contains("38400"), "{e}");
}
