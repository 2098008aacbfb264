//! The SSC-32 protocol encoder and reply parsers, the servo calibration and its configuration.

use hexapod_driver::emulator::parse_move;
use hexapod_driver::protocol::{self, Encoder, ReplyError};
use hexapod_driver::servos::{ServoConfig, ServoConfigError, Servos};
use hexapod_kinematics::LegId;
use proptest::prelude::*;

#[test]
fn group_move_text() {
    let mut e = Encoder::default();
    let mut out = String::new();
    assert_eq!(
        e.group_move(&[(5, 1600), (6, 700)], None, None, &mut out)
            .unwrap(),
        2
    );
    assert_eq!(out, "#5P1600#6P700\r");
    // Unchanged servos are omitted; nothing changed means nothing to send.
    assert_eq!(
        e.group_move(&[(5, 1600), (6, 710)], Some(500), Some(20), &mut out)
            .unwrap(),
        1
    );
    assert_eq!(out, "#6P710S500T20\r");
    assert_eq!(
        e.group_move(&[(5, 1600), (6, 710)], None, Some(20), &mut out)
            .unwrap(),
        0
    );
    assert!(out.is_empty());
    e.resend_all();
    assert_eq!(e.group_move(&[(5, 1600)], None, None, &mut out).unwrap(), 1);
    assert!(e.group_move(&[(40, 1500)], None, None, &mut out).is_err());
    assert!(e.group_move(&[(1, 3000)], None, None, &mut out).is_err());
    e.free(&[1, 2], &mut out).unwrap();
    assert_eq!(out, "#1P0#2P0\r");
    e.stop(&[3], &mut out).unwrap();
    assert_eq!(out, "STOP 3\r");
    let mut q = String::new();
    protocol::query_pulses(&[0, 17], &mut q);
    assert_eq!(q, "QP 0 QP 17\r");
}

#[test]
fn replies_parse_and_reject_garbage() {
    assert_eq!(protocol::parse_moving(b"+"), Ok(true));
    assert_eq!(protocol::parse_moving(b"."), Ok(false));
    assert!(matches!(
        protocol::parse_moving(b"x"),
        Err(ReplyError::Garbage { byte: b'x', .. })
    ));
    assert!(matches!(
        protocol::parse_moving(b""),
        Err(ReplyError::Short { .. })
    ));
    let mut out = [0u16; 3];
    protocol::parse_pulses(&[150, 80, 220], &mut out).unwrap();
    assert_eq!(out, [1500, 800, 2200]);
    assert!(matches!(
        protocol::parse_pulses(&[150, 3, 220], &mut out),
        Err(ReplyError::Garbage { position: 1, .. })
    ));
    assert!(matches!(
        protocol::parse_pulses(&[150], &mut out),
        Err(ReplyError::Short { .. })
    ));
    assert_eq!(
        protocol::parse_version(b"SSC32-V2.50USB\r"),
        Ok("SSC32-V2.50USB")
    );
    assert!(protocol::parse_version(b"SSC32").is_err());
    assert!(protocol::parse_version(b"SS\x01C\r").is_err());
}

proptest! {
    #[test]
    fn reply_parsers_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..80), n in 0usize..20) {
        let _ = protocol::parse_moving(&bytes);
        let mut out = vec![0u16; n];
        if protocol::parse_pulses(&bytes, &mut out).is_ok() {
            prop_assert!(out.iter().all(|&p| (500..=2500).contains(&p)));
        }
        if let Ok(v) = protocol::parse_version(&bytes) {
            prop_assert!(v.bytes().all(|b| (0x20..0x7F).contains(&b)));
        }
    }

    #[test]
    fn every_frame_parses_back_within_the_limits(
        angles in proptest::collection::vec(prop_oneof![-4.0f64..4.0, Just(f64::NAN), Just(f64::INFINITY)], 18..=18),
        frames in 1usize..4,
    ) {
        let servos = Servos::default_servos();
        let mut e = Encoder::default();
        let mut out = String::new();
        let mut pulses = [(0u8, 0u16); 18];
        let mut sent = [None::<u16>; 32];
        for f in 0..frames {
            let q = std::array::from_fn(|l| std::array::from_fn(|j| angles[3 * l + j] * (f as f64 + 1.0) / 2.0));
            servos.pulses(&q, &mut pulses);
            let n = e.group_move(&pulses, None, Some(20), &mut out).unwrap();
            if n == 0 {
                continue;
            }
            let line = out.strip_suffix('\r').expect("ends with CR");
            let (moves, time, freed) = parse_move(line).map_err(TestCaseError::fail)?;
            prop_assert_eq!(time, Some(20));
            prop_assert!(freed.is_empty());
            for (ch, pw) in moves {
                sent[ch as usize] = Some(pw);
                prop_assert!((800..=2200).contains(&pw));
            }
            // The board now holds exactly the pulses computed.
            for &(ch, pw) in &pulses {
                prop_assert_eq!(sent[ch as usize], Some(pw));
            }
        }
    }
}

#[test]
fn calibration_maps_angles_to_pulses_and_back() {
    let s = Servos::default_servos();
    for leg in LegId::ALL {
        for j in 0..3 {
            for a in [-1.5, -0.4, 0.0, 0.3, 1.5] {
                let p = s.pulse(leg, j, a);
                assert!(!p.clamped);
                assert!((s.angle(leg, j, p.us) - a).abs() <= 0.5 / 445.63 + 1e-12);
            }
            // ±π/2 spans 800–2200 µs; beyond is clamped and reported.
            let p = s.pulse(leg, j, 2.0);
            assert!(p.clamped && p.us == 2200);
            assert!(s.pulse(leg, j, f64::NAN).clamped);
        }
    }
    let reversed = ServoConfig::parse(
        &hexapod_driver::DEFAULT_SERVOS_TOML.replacen(
            "direction = [1, 1, 1]",
            "direction = [-1, 1, 1]",
            1,
        ),
        "servos.toml",
    )
    .unwrap();
    let l = LegId::ALL
        .iter()
        .find(|l| reversed.leg(**l).direction[0] == -1)
        .unwrap();
    assert!(reversed.pulse(*l, 0, 0.5).us < 1500);
    // The TOML round trip keeps everything.
    let again = ServoConfig::parse(&s.to_toml(), "round-trip.toml").unwrap();
    assert_eq!(again, s);
}

fn invalid_key(text: &str) -> String {
    match ServoConfig::parse(text, "servos.toml") {
        Err(ServoConfigError::Invalid { key, file, .. }) => {
            assert_eq!(file, "servos.toml");
            key
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn bad_calibrations_name_the_key() {
    let d = hexapod_driver::DEFAULT_SERVOS_TOML;
    assert_eq!(
        invalid_key(&d.replace("baud = 115200", "baud = 57600")),
        "baud"
    );
    assert_eq!(
        invalid_key(&d.replacen("channels = [0, 1, 2]", "channels = [0, 1, 16]", 1)).as_str(),
        "legs.R1.channels[2]"
    );
    assert_eq!(
        invalid_key(&d.replacen("direction = [1, 1, 1]", "direction = [1, 2, 1]", 1)),
        "legs.L1.direction[1]"
    );
    assert_eq!(
        invalid_key(&d.replacen("min_us = [800, 800, 800]", "min_us = [400, 800, 800]", 1)),
        "legs.L1.min_us/max_us[0]"
    );
    assert_eq!(
        invalid_key(&d.replacen(
            "center_us = [1500.0, 1500.0, 1500.0]",
            "center_us = [2300.0, 1500.0, 1500.0]",
            1
        )),
        "legs.L1.center_us[0]"
    );
    assert_eq!(
        invalid_key(&d.replacen("[legs.L1]", "[legs.X9]", 1)),
        "legs.X9"
    );
    let e = ServoConfig::parse("baud = [", "servos.toml")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("servos.toml"), "{e}");
}

proptest! {
    #[test]
    fn calibration_parser_never_panics(s in "\\PC{0,300}") {
        let _ = ServoConfig::parse(&s, "fuzz.toml");
    }
}
