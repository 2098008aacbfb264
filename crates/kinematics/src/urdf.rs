//! The robot as URDF: the body and 18 links with their masses and inertias, 18 revolute joints
//! at their zero-angle frames, simple collision and visual shapes. Readable by ROS tools,
//! MuJoCo, rapier's URDF loader and Foxglove's URDF panel.
//!
//! Each link's frame is its Craig modified-DH frame `{i}` (the joint turns about its z axis);
//! a joint's origin is the parent frame ← `{i}` at zero angle (for the coxa: the body ← the
//! mount ← `{1}`). The foot is an 8 mm sphere at the foot point.

use std::fmt::Write;

use nalgebra::{Matrix3, Vector3};

use crate::leg::LegId;
use crate::model::{MassProperties, Robot, Transform};

/// Radius of the foot sphere, m.
pub const FOOT_RADIUS_M: f64 = 0.008;
/// Radius of the femur's and tibia's cylinders, m.
pub const LIMB_RADIUS_M: f64 = 0.008;
/// How far along the tibia toward the foot its cylinder reaches (short of the foot sphere, so
/// the foot alone touches the floor).
pub const TIBIA_CYLINDER_FRACTION: f64 = 0.7;
/// Servo stall torque (HS-645MG at 6 V), N·m, and no-load speed, rad/s: the joints' `effort`
/// and `velocity` limits.
pub const SERVO_EFFORT_N_M: f64 = 0.94;
pub const SERVO_VELOCITY_RAD_S: f64 = 7.1574;

const LINKS: [&str; 3] = ["coxa", "femur", "tibia"];

/// The link name of leg `leg`'s link `k` (0 coxa, 1 femur, 2 tibia), e.g. `L1_femur`.
pub fn link_name(leg: LegId, k: usize) -> String {
    format!("{}_{}", leg.name(), LINKS[k])
}

/// The joint name of leg `leg`'s joint `k`, e.g. `L1_femur_joint`.
pub fn joint_name(leg: LegId, k: usize) -> String {
    format!("{}_joint", link_name(leg, k))
}

/// `v` rounded to 1e-12 (no `-0`, no 1e-19 noise in the file).
fn num(v: f64) -> f64 {
    (v * 1e12).round() / 1e12 + 0.0
}

fn origin(t: &Transform) -> String {
    let p = t.translation.vector;
    let (r, pi, y) = t.rotation.euler_angles();
    format!(
        r#"<origin xyz="{} {} {}" rpy="{} {} {}"/>"#,
        num(p.x),
        num(p.y),
        num(p.z),
        num(r),
        num(pi),
        num(y)
    )
}

fn inertial(out: &mut String, m: &MassProperties) {
    let i: &Matrix3<f64> = &m.inertia;
    let _ = writeln!(
        out,
        r#"    <inertial>
      <origin xyz="{} {} {}" rpy="0 0 0"/>
      <mass value="{}"/>
      <inertia ixx="{}" ixy="{}" ixz="{}" iyy="{}" iyz="{}" izz="{}"/>
    </inertial>"#,
        m.com.x,
        m.com.y,
        m.com.z,
        m.mass,
        i[(0, 0)],
        i[(0, 1)],
        i[(0, 2)],
        i[(1, 1)],
        i[(1, 2)],
        i[(2, 2)]
    );
}

/// A capsule-like cylinder from the link origin to `end` (link frame), as `<visual>` and
/// `<collision>`.
fn limb(out: &mut String, end: &Vector3<f64>, radius: f64) {
    let len = end.norm();
    if len < 1e-6 {
        return;
    }
    let mid = end / 2.0;
    // Rotate the cylinder's z axis onto `end`.
    let dir = end / len;
    let rot = nalgebra::Rotation3::rotation_between(&Vector3::z(), &dir).unwrap_or_else(|| {
        nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });
    let t = Transform::from_parts(nalgebra::Translation3::from(mid), rot);
    for tag in ["visual", "collision"] {
        let _ = writeln!(
            out,
            r#"    <{tag}>
      {}
      <geometry><cylinder radius="{radius}" length="{len}"/></geometry>
    </{tag}>"#,
            origin(&t)
        );
    }
}

impl Robot {
    /// The robot description as a URDF document.
    pub fn to_urdf(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(out, r#"<?xml version="1.0"?>"#);
        let _ = writeln!(out, r#"<robot name="{}">"#, xml_escape(&self.name));
        let (hx, hy) = self.body_half_extent();
        let _ = writeln!(out, r#"  <link name="body">"#);
        inertial(&mut out, &self.body);
        for tag in ["visual", "collision"] {
            let _ = writeln!(
                out,
                r#"    <{tag}>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="{} {} 0.04"/></geometry>
    </{tag}>"#,
                2.0 * hx,
                2.0 * hy
            );
        }
        let _ = writeln!(out, "  </link>");
        for leg in self.legs() {
            let zero = leg.link_transforms(&[0.0; 3]);
            for k in 0..3 {
                let _ = writeln!(out, r#"  <link name="{}">"#, link_name(leg.id, k));
                inertial(&mut out, &leg.links[k].mass);
                let end = if k == 2 {
                    leg.foot_in_tibia() * TIBIA_CYLINDER_FRACTION
                } else {
                    zero[k + 1].translation.vector
                };
                limb(&mut out, &end, LIMB_RADIUS_M);
                if k == 2 {
                    let f = leg.foot_in_tibia();
                    for tag in ["visual", "collision"] {
                        let _ = writeln!(
                            out,
                            r#"    <{tag}>
      <origin xyz="{} {} {}" rpy="0 0 0"/>
      <geometry><sphere radius="{FOOT_RADIUS_M}"/></geometry>
    </{tag}>"#,
                            f.x, f.y, f.z
                        );
                    }
                }
                let _ = writeln!(out, "  </link>");
                let parent = if k == 0 {
                    "body".to_owned()
                } else {
                    link_name(leg.id, k - 1)
                };
                let joint_origin = if k == 0 { leg.mount * zero[0] } else { zero[k] };
                let (lo, hi) = leg.links[k].limits;
                let _ = writeln!(
                    out,
                    r#"  <joint name="{}" type="revolute">
    <parent link="{parent}"/>
    <child link="{}"/>
    {}
    <axis xyz="0 0 1"/>
    <limit lower="{lo}" upper="{hi}" effort="{SERVO_EFFORT_N_M}" velocity="{SERVO_VELOCITY_RAD_S}"/>
  </joint>"#,
                    joint_name(leg.id, k),
                    link_name(leg.id, k),
                    origin(&joint_origin)
                );
            }
        }
        let _ = writeln!(out, "</robot>");
        out
    }
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
