//! Loading and validating robot descriptions.

use hexapod_kinematics::config::DEFAULT_ROBOT_NAME;
use hexapod_kinematics::{ConfigError, DEFAULT_ROBOT_TOML, Robot, RobotConfig, load_robot};
use proptest::prelude::*;

const FILE: &str = "robot.toml";

fn load_text(text: &str) -> Result<Robot, ConfigError> {
    Robot::from_config(&RobotConfig::parse(text, FILE)?, FILE)
}

/// Replace the first occurrence of `from` after the line `section` with `to`.
fn edit(section: &str, from: &str, to: &str) -> String {
    let start = DEFAULT_ROBOT_TOML.find(section).expect("section exists");
    let rel = DEFAULT_ROBOT_TOML[start..].find(from).expect("key exists");
    let at = start + rel;
    format!(
        "{}{}{}",
        &DEFAULT_ROBOT_TOML[..at],
        to,
        &DEFAULT_ROBOT_TOML[at + from.len()..]
    )
}

fn invalid_key(r: Result<Robot, ConfigError>) -> (String, String) {
    match r {
        Err(ConfigError::Invalid {
            key,
            expected,
            file,
            ..
        }) => {
            assert_eq!(file, FILE);
            (key, expected)
        }
        other => panic!("expected a validation error, got {other:?}"),
    }
}

#[test]
fn default_description_loads_and_matches_the_seed() {
    let r = Robot::seed();
    // App. B's parts add up to the measured 2.608 kg (Table B.1) within 0.1 %.
    assert!(
        (r.total_mass() - 2.608).abs() / 2.608 < 1e-3,
        "{}",
        r.total_mass()
    );
    assert_eq!(r.standing_height, 0.15);
    let cfg = RobotConfig::parse(DEFAULT_ROBOT_TOML, DEFAULT_ROBOT_NAME).unwrap();
    assert_eq!(cfg.legs.len(), 6);
}

#[test]
fn description_round_trips_through_toml() {
    let cfg = RobotConfig::default_robot();
    let again = RobotConfig::parse(&cfg.to_toml(), "again").unwrap();
    assert_eq!(cfg, again);
}

#[test]
fn missing_key_names_the_file_and_the_key() {
    let text = edit("[leg_types.corner.femur]", "mass_kg = 0.03411514\n", "");
    let err = load_text(&text).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, ConfigError::Parse { .. }));
    assert!(msg.starts_with("robot.toml:"), "{msg}");
    assert!(msg.contains("mass_kg"), "{msg}");
}

#[test]
fn wrong_type_names_the_key() {
    let text = edit(
        "[leg_types.corner.femur]",
        "mass_kg = 0.03411514",
        "mass_kg = \"light\"",
    );
    let msg = load_text(&text).unwrap_err().to_string();
    assert!(msg.contains("mass_kg") || msg.contains("line"), "{msg}");
    assert!(msg.contains("float") || msg.contains("string"), "{msg}");
}

#[test]
fn unknown_key_is_rejected() {
    let text = edit(
        "[leg_types.corner.femur]",
        "mass_kg =",
        "mas_kg = 1.0\nmass_kg =",
    );
    let msg = load_text(&text).unwrap_err().to_string();
    assert!(msg.contains("mas_kg"), "{msg}");
}

#[test]
fn negative_mass_is_rejected() {
    let text = edit(
        "[leg_types.corner.femur]",
        "mass_kg = 0.03411514",
        "mass_kg = -0.034",
    );
    let (key, expected) = invalid_key(load_text(&text));
    assert_eq!(key, "leg_types.corner.femur.mass_kg");
    assert!(expected.contains("positive mass"));
}

#[test]
fn non_symmetric_inertia_is_rejected() {
    let text = edit(
        "[leg_types.middle.tibia]",
        "[0.00000021, 0.00009091, 0.00000074]",
        "[0.00000521, 0.00009091, 0.00000074]",
    );
    let (key, expected) = invalid_key(load_text(&text));
    assert_eq!(key, "leg_types.middle.tibia.inertia_kg_m2[0][1]");
    assert!(expected.contains("symmetric"));
}

#[test]
fn non_positive_definite_inertia_is_rejected() {
    let text = edit(
        "[body]",
        "[0.00150127, 0.00001705",
        "[-0.00150127, 0.00001705",
    );
    let (key, expected) = invalid_key(load_text(&text));
    assert_eq!(key, "body.inertia_kg_m2");
    assert!(expected.contains("positive-definite"));
}

#[test]
fn physically_impossible_inertia_is_rejected() {
    // Positive definite but violating Ixx + Iyy ≥ Izz.
    let text = edit(
        "[leg_types.corner.femur]",
        "[0.0, 0.0, 0.00001380]",
        "[0.0, 0.0, 0.00009000]",
    );
    let (key, expected) = invalid_key(load_text(&text));
    assert_eq!(key, "leg_types.corner.femur.inertia_kg_m2");
    assert!(expected.contains("triangle"));
}

#[test]
fn out_of_range_limit_is_rejected() {
    let text = edit(
        "[leg_types.corner.tibia]",
        "limits_rad = [-1.5707963267948966, 1.5707963267948966]",
        "limits_rad = [-4.0, 1.5707963267948966]",
    );
    let (key, expected) = invalid_key(load_text(&text));
    assert_eq!(key, "leg_types.corner.tibia.limits_rad");
    assert!(expected.contains("min < max"));
    let text = edit(
        "[leg_types.corner.tibia]",
        "limits_rad = [-1.5707963267948966, 1.5707963267948966]",
        "limits_rad = [1.0, 0.5]",
    );
    assert_eq!(
        invalid_key(load_text(&text)).0,
        "leg_types.corner.tibia.limits_rad"
    );
}

#[test]
fn literal_middle_coxa_alpha_of_the_seed_is_explained() {
    let text = edit(
        "[leg_types.middle.coxa]",
        "alpha_rad = 0.0",
        "alpha_rad = 3.141592653589793",
    );
    let (key, expected) = invalid_key(load_text(&text));
    assert_eq!(key, "leg_types.middle.coxa.alpha_rad");
    assert!(expected.contains("servo direction"), "{expected}");
}

#[test]
fn legs_must_be_the_six_each_once() {
    let text = edit("id = \"L3\"", "id = \"L3\"", "id = \"L1\"");
    let (key, _) = invalid_key(load_text(&text));
    assert_eq!(key, "legs[2].id");
    let text = edit("id = \"L3\"", "id = \"L3\"", "id = \"X9\"");
    let (key, expected) = invalid_key(load_text(&text));
    assert_eq!(key, "legs[2].id");
    assert!(expected.contains("L1, L2"));
    let text = edit(
        "id = \"R2\"",
        "leg_type = \"middle\"",
        "leg_type = \"hind\"",
    );
    let (key, expected) = invalid_key(load_text(&text));
    assert_eq!(key, "legs[4].leg_type");
    assert!(expected.contains("corner"), "{expected}");
}

#[test]
fn unreachable_normal_foot_is_rejected() {
    let text = edit(
        "id = \"R1\"",
        "normal_foot_m = [0.16321067811865476, -0.12321067811865476]",
        "normal_foot_m = [0.5, -0.5]",
    );
    let (key, expected) = invalid_key(load_text(&text));
    assert_eq!(key, "legs[3].normal_foot_m");
    assert!(expected.contains("reaches"));
}

#[test]
fn non_positive_standing_height_is_rejected() {
    let text = edit(
        "standing_height_m",
        "standing_height_m = 0.15",
        "standing_height_m = 0.0",
    );
    assert_eq!(invalid_key(load_text(&text)).0, "standing_height_m");
}

#[test]
fn missing_file_names_the_path() {
    let err = load_robot(std::path::Path::new("/nonexistent/robot.toml")).unwrap_err();
    assert!(matches!(err, ConfigError::Io { .. }));
    assert!(err.to_string().contains("/nonexistent/robot.toml"));
}

#[test]
fn file_loads_from_disk() {
    let dir = std::env::temp_dir().join(format!("hexapod-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("robot.toml");
    std::fs::write(&path, DEFAULT_ROBOT_TOML).unwrap();
    let r = load_robot(&path).unwrap();
    assert_eq!(r, Robot::seed());
    std::fs::remove_dir_all(&dir).ok();
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// Arbitrary corruption of the file (a deleted span, a replaced byte) never panics: it
    /// loads or gives an error that names the file.
    #[test]
    fn corrupted_files_never_panic(start in 0usize..DEFAULT_ROBOT_TOML.len(), len in 0usize..40, byte in 32u8..127) {
        let mut bytes = DEFAULT_ROBOT_TOML.as_bytes().to_vec();
        let end = (start + len).min(bytes.len());
        bytes.drain(start..end);
        if start < bytes.len() {
            bytes[start] = byte;
        }
        let text = String::from_utf8_lossy(&bytes);
        if let Err(e) = load_text(&text) {
            prop_assert!(e.to_string().starts_with("robot.toml:"));
        }
    }

    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,200}") {
        let _ = load_text(&text);
    }
}
