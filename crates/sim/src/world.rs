//! A randomized robot and world: the plant the controller was not tuned on.
//!
//! The controller keeps its nominal robot description, camera calibration and course; the
//! simulator runs a draw of the plant within the stated ranges ([`WorldRanges`]). This is
//! domain randomization as legged-robot work uses it (friction, added mass, motor strength),
//! extended to what a line-following robot sees (camera mounting, lighting, tape).
//!
//! A draw is a pure function of its seed ([`WorldDraw::draw`]) and serializes whole, so a
//! run's log records it and any run replays.

use hexapod_kinematics::RobotConfig;
use hexapod_kinematics::nalgebra::{Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use crate::{FrictionModel, PinholeCamera, RapierParams, RenderOptions, SimParams};

/// The ranges a draw is taken from (uniform unless stated), with why.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WorldRanges {
    /// Probability of the stick–slip (Coulomb) foot model instead of the seed's viscous one on
    /// the thesis model: the two bracket how the real feet behave (creep against grip).
    pub stick_slip_probability: f64,
    /// Coulomb μ of the feet, [lo, hi]: rubber tips on painted board and lino, 0.45–0.9 (the
    /// nominal 0.6 in the middle; below 0.45 the seed's course rules would not hold a tripod
    /// on its ramps).
    pub friction_coefficient: [f64; 2],
    /// Viscous friction's scale, ±: the seed fits c₂ from one floor (eq. 7.50).
    pub viscous_friction_scale: f64,
    /// Body and leg masses' scale, ± (the issue's ±15 %: battery packs and cabling vary).
    pub mass_scale: f64,
    /// Servo speed limit and loop gains' scale, ± (±15 %: HS-645MG units and supply voltage).
    pub servo_scale: f64,
    /// Camera mounting errors the controller does not know: pitch, yaw (rad) and height (m), ±.
    pub camera_pitch_rad: f64,
    pub camera_yaw_rad: f64,
    pub camera_height_m: f64,
    /// Lighting: overall gain, ± (±30 %: a hall's lights against a window).
    pub light_gain: f64,
    /// Vignetting at the frame corners, [lo, hi].
    pub vignetting: [f64; 2],
    /// Probability of a specular highlight on the tape, and its level's range.
    pub highlight_probability: f64,
    pub highlight_level: [f64; 2],
    /// Sensor noise, standard deviation in 8-bit levels, [lo, hi].
    pub noise_std: [f64; 2],
    /// Tape width, m, [lo, hi]: 15–25 mm electrical and gaffer tapes (the seed's 19 mm).
    pub tape_width_m: [f64; 2],
    /// The start pose's offset from the tape: sideways (m) and in heading (rad), ±.
    pub start_lateral_m: f64,
    pub start_yaw_rad: f64,
}

impl Default for WorldRanges {
    fn default() -> Self {
        Self {
            stick_slip_probability: 0.5,
            friction_coefficient: [0.45, 0.9],
            viscous_friction_scale: 0.2,
            mass_scale: 0.15,
            servo_scale: 0.15,
            camera_pitch_rad: 3f64.to_radians(),
            camera_yaw_rad: 2f64.to_radians(),
            camera_height_m: 0.005,
            light_gain: 0.3,
            vignetting: [0.0, 0.35],
            highlight_probability: 0.5,
            highlight_level: [120.0, 220.0],
            noise_std: [1.0, 6.0],
            tape_width_m: [0.015, 0.025],
            start_lateral_m: 0.03,
            start_yaw_rad: 5f64.to_radians(),
        }
    }
}

/// One draw of the plant. [`WorldDraw::nominal`] is the seed's robot and world, unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WorldDraw {
    /// The draw's seed (0 for the nominal world).
    pub seed: u64,
    /// The thesis model's foot friction; rapier's feet are always Coulomb.
    pub friction: FrictionModel,
    pub friction_coefficient: f64,
    pub viscous_friction_scale: f64,
    pub body_mass_scale: f64,
    pub leg_mass_scale: f64,
    pub servo_speed_scale: f64,
    pub servo_gain_scale: f64,
    pub camera_pitch_rad: f64,
    pub camera_yaw_rad: f64,
    pub camera_height_m: f64,
    pub light_gain: f64,
    pub vignetting: f64,
    pub highlight_level: f64,
    pub noise_std: f64,
    /// The tape's true width, m (None: the course's).
    pub tape_width_m: Option<f64>,
    pub start_lateral_m: f64,
    pub start_yaw_rad: f64,
}

impl WorldDraw {
    /// The seed's robot and world as the simulator runs them by default.
    pub fn nominal(friction: FrictionModel) -> WorldDraw {
        let r = RenderOptions::realistic();
        WorldDraw {
            seed: 0,
            friction,
            friction_coefficient: crate::ContactParams::default().friction_coefficient,
            viscous_friction_scale: 1.0,
            body_mass_scale: 1.0,
            leg_mass_scale: 1.0,
            servo_speed_scale: 1.0,
            servo_gain_scale: 1.0,
            camera_pitch_rad: 0.0,
            camera_yaw_rad: 0.0,
            camera_height_m: 0.0,
            light_gain: 1.0,
            vignetting: r.vignetting,
            highlight_level: r.highlight_level as f64,
            noise_std: r.noise_std,
            tape_width_m: None,
            start_lateral_m: 0.0,
            start_yaw_rad: 0.0,
        }
    }

    /// A draw from `ranges`, a pure function of `seed`.
    pub fn draw(seed: u64, ranges: &WorldRanges) -> WorldDraw {
        // Spread nearby seeds over the generator's state.
        let mut rng = Pcg64Mcg::seed_from_u64(seed ^ 0x05EE_D0FA_3A11);
        let mut sym = |r: f64| {
            if r > 0.0 {
                rng.random_range(-r..=r)
            } else {
                0.0
            }
        };
        let body_mass_scale = 1.0 + sym(ranges.mass_scale);
        let leg_mass_scale = 1.0 + sym(ranges.mass_scale);
        let servo_speed_scale = 1.0 + sym(ranges.servo_scale);
        let servo_gain_scale = 1.0 + sym(ranges.servo_scale);
        let viscous_friction_scale = 1.0 + sym(ranges.viscous_friction_scale);
        let camera_pitch_rad = sym(ranges.camera_pitch_rad);
        let camera_yaw_rad = sym(ranges.camera_yaw_rad);
        let camera_height_m = sym(ranges.camera_height_m);
        let light_gain = 1.0 + sym(ranges.light_gain);
        let start_lateral_m = sym(ranges.start_lateral_m);
        let start_yaw_rad = sym(ranges.start_yaw_rad);
        let mut span = |r: [f64; 2]| {
            if r[1] > r[0] {
                rng.random_range(r[0]..=r[1])
            } else {
                r[0]
            }
        };
        let friction_coefficient = span(ranges.friction_coefficient);
        let vignetting = span(ranges.vignetting);
        let noise_std = span(ranges.noise_std);
        let tape_width_m = Some(span(ranges.tape_width_m));
        let highlight = span(ranges.highlight_level);
        let highlight_level = if rng.random_bool(ranges.highlight_probability.clamp(0.0, 1.0)) {
            highlight
        } else {
            0.0
        };
        let friction = if rng.random_bool(ranges.stick_slip_probability.clamp(0.0, 1.0)) {
            FrictionModel::StickSlip
        } else {
            FrictionModel::Viscous
        };
        WorldDraw {
            seed,
            friction,
            friction_coefficient,
            viscous_friction_scale,
            body_mass_scale,
            leg_mass_scale,
            servo_speed_scale,
            servo_gain_scale,
            camera_pitch_rad,
            camera_yaw_rad,
            camera_height_m,
            light_gain,
            vignetting,
            highlight_level,
            noise_std,
            tape_width_m,
            start_lateral_m,
            start_yaw_rad,
        }
    }

    /// The plant's robot description: the body's and the legs' masses (and their inertias with
    /// them: the same shapes, denser or lighter) scaled.
    pub fn robot(&self, nominal: &RobotConfig) -> RobotConfig {
        let mut cfg = nominal.clone();
        let scale = |m: &mut f64, i: &mut [[f64; 3]; 3], s: f64| {
            *m *= s;
            for row in i.iter_mut() {
                for v in row.iter_mut() {
                    *v *= s;
                }
            }
        };
        scale(
            &mut cfg.body.mass_kg,
            &mut cfg.body.inertia_kg_m2,
            self.body_mass_scale,
        );
        for t in cfg.leg_types.values_mut() {
            for link in [&mut t.coxa, &mut t.femur, &mut t.tibia] {
                scale(
                    &mut link.mass_kg,
                    &mut link.inertia_kg_m2,
                    self.leg_mass_scale,
                );
            }
        }
        cfg
    }

    fn servo(&self, s: &mut crate::ServoParams) {
        s.speed_limit_rad_s *= self.servo_speed_scale;
        s.b *= self.servo_gain_scale;
        s.c *= self.servo_gain_scale;
    }

    /// The thesis model's parameters for this plant.
    pub fn apply_thesis(&self, p: &mut SimParams) {
        self.servo(&mut p.servo);
        p.contact.friction = self.friction;
        p.contact.friction_coefficient = self.friction_coefficient;
        p.contact.viscous_friction_n_s_m *= self.viscous_friction_scale;
    }

    /// The rapier model's parameters for this plant.
    pub fn apply_rapier(&self, p: &mut RapierParams) {
        self.servo(&mut p.servo);
        p.friction_coefficient = self.friction_coefficient;
    }

    /// The camera as it is truly mounted: pitched down (about the body's y axis), turned (about
    /// its z axis) and raised by the draw's errors.
    pub fn camera(&self, nominal: &PinholeCamera) -> PinholeCamera {
        let mut cam = *nominal;
        let turn = Rotation3::from_axis_angle(&Vector3::z_axis(), self.camera_yaw_rad)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), self.camera_pitch_rad);
        cam.mount.rotation = turn * cam.mount.rotation;
        cam.mount.translation.vector.z += self.camera_height_m;
        cam
    }

    /// The renderer's options under this draw's lighting and sensor; `seed` picks the noise.
    pub fn render(&self, base: &RenderOptions) -> RenderOptions {
        let g =
            |c: [u8; 3]| c.map(|v| (v as f64 * self.light_gain).round().clamp(0.0, 255.0) as u8);
        RenderOptions {
            white_rgb: g(base.white_rgb),
            grey_rgb: g(base.grey_rgb),
            brown_rgb: g(base.brown_rgb),
            tape_rgb: g(base.tape_rgb),
            background_rgb: g(base.background_rgb),
            noise_std: self.noise_std,
            vignetting: self.vignetting,
            highlight_level: self.highlight_level.round().clamp(0.0, 255.0) as u8,
            seed: base.seed ^ self.seed,
            ..*base
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_deterministic_and_within_their_ranges() {
        let r = WorldRanges::default();
        for seed in 0..200 {
            let a = WorldDraw::draw(seed, &r);
            assert_eq!(a, WorldDraw::draw(seed, &r));
            assert!((a.body_mass_scale - 1.0).abs() <= r.mass_scale);
            assert!((a.leg_mass_scale - 1.0).abs() <= r.mass_scale);
            assert!((a.servo_speed_scale - 1.0).abs() <= r.servo_scale);
            assert!(a.camera_pitch_rad.abs() <= r.camera_pitch_rad);
            assert!(a.camera_yaw_rad.abs() <= r.camera_yaw_rad);
            assert!(a.camera_height_m.abs() <= r.camera_height_m);
            assert!((a.light_gain - 1.0).abs() <= r.light_gain);
            let w = a.tape_width_m.unwrap();
            assert!((r.tape_width_m[0]..=r.tape_width_m[1]).contains(&w));
            assert!(
                (r.friction_coefficient[0]..=r.friction_coefficient[1])
                    .contains(&a.friction_coefficient)
            );
        }
        assert_ne!(WorldDraw::draw(1, &r), WorldDraw::draw(2, &r));
    }

    #[test]
    fn the_plants_mass_scales_and_the_robot_still_loads() {
        let nominal = RobotConfig::default_robot();
        let mut d = WorldDraw::nominal(FrictionModel::Viscous);
        d.body_mass_scale = 1.1;
        d.leg_mass_scale = 0.9;
        let cfg = d.robot(&nominal);
        assert!((cfg.body.mass_kg - 1.1 * nominal.body.mass_kg).abs() < 1e-12);
        let total = |c: &RobotConfig| {
            let r = hexapod_kinematics::Robot::from_config(c, "test").unwrap();
            r.total_mass()
        };
        let legs_nominal = total(&nominal) - nominal.body.mass_kg;
        let legs = total(&cfg) - cfg.body.mass_kg;
        assert!((legs - 0.9 * legs_nominal).abs() < 1e-9);
    }

    #[test]
    fn the_camera_pitches_down_and_the_image_moves_up() {
        let (cam, _) = crate::seed_camera().unwrap();
        let mut d = WorldDraw::nominal(FrictionModel::Viscous);
        d.camera_pitch_rad = 2f64.to_radians();
        let tilted = d.camera(&cam);
        // A floor point ahead is seen lower in the nominal image than … the camera pitched
        // further down sees it higher up (smaller v).
        let p = Vector3::new(0.35, 0.0, -0.15);
        let v0 = cam.project_body(&p).unwrap().y;
        let v1 = tilted.project_body(&p).unwrap().y;
        assert!(v1 < v0, "{v1} !< {v0}");
        // Nominal: no change at all.
        let same = WorldDraw::nominal(FrictionModel::Viscous).camera(&cam);
        assert!((same.project_body(&p).unwrap() - cam.project_body(&p).unwrap()).norm() < 1e-9);
    }
}
