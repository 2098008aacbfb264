//! Foxglove's well-known messages for the log, as the `foxglove` crate's typed (protobuf)
//! messages: the course and the robot as 3D scenes, the camera image, the detected goal points
//! as image annotations, and the mission's events as log lines.

use foxglove::messages::{
    Color, CompressedImage, CubePrimitive, CylinderPrimitive, ImageAnnotations, LinePrimitive, Log,
    Point2, Point3, PointsAnnotation, Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive,
    TextPrimitive, Timestamp, Vector3,
};
use hexapod_kinematics::nalgebra::{Rotation3, UnitQuaternion, Vector3 as V3};
use hexapod_kinematics::urdf::{FOOT_RADIUS_M, LIMB_RADIUS_M, TIBIA_CYLINDER_FRACTION, link_name};
use hexapod_kinematics::{ImageFrame, Robot};
use hexapod_nav::{Course, EdgeKind};
use hexapod_sim::PinholeCamera;

/// The camera's frame id (fixed to the body; its pose is the camera mount).
pub const CAMERA_FRAME: &str = "camera";

pub fn timestamp(t: f64) -> Timestamp {
    let t = t.max(0.0);
    Timestamp::new(
        t.floor().min(u32::MAX as f64) as u32,
        (t.fract() * 1e9) as u32,
    )
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

fn pose(p: V3<f64>, q: UnitQuaternion<f64>) -> Option<Pose> {
    Some(Pose {
        position: Some(Vector3 {
            x: p.x,
            y: p.y,
            z: p.z,
        }),
        orientation: Some(Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        }),
    })
}

fn size(x: f64, y: f64, z: f64) -> Option<Vector3> {
    Some(Vector3 { x, y, z })
}

/// The course in the `world` frame: each edge's tape as a line strip as wide as the tape
/// (black; brown over difficult terrain), off-line edges as thin grey lines between their
/// nodes, and the nodes as rings with their ids.
pub fn course_scene(course: &Course) -> SceneUpdate {
    let mut lines = Vec::new();
    let mut spheres = Vec::new();
    let mut texts = Vec::new();
    let z = 0.001;
    for e in &course.edges {
        let (points, thickness, col) = match &e.tape {
            Some(t) => {
                let n = ((t.length() / 0.02).ceil() as usize).max(1);
                let pts = (0..=n)
                    .map(|i| {
                        let p = t.point_at(t.length() * i as f64 / n as f64);
                        Point3 { x: p.x, y: p.y, z }
                    })
                    .collect();
                let col = if e.kind == EdgeKind::Terrain {
                    color(0.45, 0.3, 0.15, 1.0)
                } else {
                    color(0.05, 0.05, 0.05, 1.0)
                };
                (pts, course.tape_width, col)
            }
            None => {
                let (a, b) = (course.nodes[e.from].position, course.nodes[e.to].position);
                (
                    vec![Point3 { x: a.x, y: a.y, z }, Point3 { x: b.x, y: b.y, z }],
                    0.01,
                    color(0.6, 0.6, 0.6, 0.8),
                )
            }
        };
        lines.push(LinePrimitive {
            r#type: 0, // LINE_STRIP
            pose: pose(V3::zeros(), UnitQuaternion::identity()),
            thickness,
            scale_invariant: false,
            points,
            color: col,
            ..Default::default()
        });
    }
    for n in &course.nodes {
        let p = V3::new(n.position.x, n.position.y, 0.002);
        spheres.push(SpherePrimitive {
            pose: pose(p, UnitQuaternion::identity()),
            size: size(0.12, 0.12, 0.004),
            color: color(0.1, 0.35, 0.9, 0.6),
        });
        texts.push(TextPrimitive {
            pose: pose(p + V3::new(0.0, 0.0, 0.1), UnitQuaternion::identity()),
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: color(0.1, 0.2, 0.7, 1.0),
            text: n.id.to_string(),
        });
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(timestamp(0.0)),
            frame_id: "world".into(),
            id: "course".into(),
            frame_locked: false,
            lines,
            spheres,
            texts,
            ..Default::default()
        }],
    }
}

/// A cylinder from a link frame's origin to `end` (link frame), as `hexapodd urdf` draws it.
fn limb(end: &V3<f64>, radius: f64, col: Option<Color>) -> Option<CylinderPrimitive> {
    let len = end.norm();
    if len < 1e-6 {
        return None;
    }
    let rot = Rotation3::rotation_between(&V3::z(), &(end / len))
        .unwrap_or_else(|| Rotation3::from_axis_angle(&V3::x_axis(), std::f64::consts::PI));
    Some(CylinderPrimitive {
        pose: pose(end / 2.0, UnitQuaternion::from_rotation_matrix(&rot)),
        size: size(2.0 * radius, 2.0 * radius, len),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: col,
    })
}

/// The camera's field of view as lines in the body frame: from the lens to the four image
/// corners' rays where they meet the floor of the standing robot (`floor_z` in the body frame),
/// and that footprint on the floor. A ray that misses the floor ends 1 m out.
pub fn camera_frustum(camera: &PinholeCamera, floor_z: f64) -> SceneEntity {
    let o = camera.mount.translation.vector;
    let (w, h) = (camera.width as f64 - 0.5, camera.height as f64 - 0.5);
    let corners: Vec<V3<f64>> = [(-0.5, -0.5), (w, -0.5), (w, h), (-0.5, h)]
        .iter()
        .map(|&(u, v)| {
            camera.floor_point(u, v, floor_z).unwrap_or_else(|| {
                o + (camera.mount.rotation * camera.ray_camera(u, v)).normalize()
            })
        })
        .collect();
    let p = |v: &V3<f64>| Point3 {
        x: v.x,
        y: v.y,
        z: v.z,
    };
    let col = color(1.0, 0.8, 0.1, 0.9);
    let rays = LinePrimitive {
        r#type: 2, // LINE_LIST
        pose: pose(V3::zeros(), UnitQuaternion::identity()),
        thickness: 2.0,
        scale_invariant: true,
        points: corners.iter().flat_map(|c| [p(&o), p(c)]).collect(),
        color: col,
        ..Default::default()
    };
    let footprint = LinePrimitive {
        r#type: 1, // LINE_LOOP
        points: corners.iter().map(p).collect(),
        ..rays.clone()
    };
    SceneEntity {
        timestamp: Some(timestamp(0.0)),
        frame_id: "body".into(),
        id: CAMERA_FRAME.into(),
        frame_locked: true,
        lines: vec![rays, footprint],
        ..Default::default()
    }
}

/// The robot's links as primitives, each locked to its frame (`body`, `L1_coxa` … `R3_tibia`:
/// the frames `/tf` and `/tf/legs` move), so the 3D panel shows the robot walking without a
/// URDF; with `camera`, its field of view ([`camera_frustum`]).
pub fn robot_scene(robot: &Robot, camera: Option<&PinholeCamera>) -> SceneUpdate {
    let (hx, hy) = robot.body_half_extent();
    let mut entities = vec![SceneEntity {
        timestamp: Some(timestamp(0.0)),
        frame_id: "body".into(),
        id: "body".into(),
        frame_locked: true,
        cubes: vec![CubePrimitive {
            pose: pose(V3::zeros(), UnitQuaternion::identity()),
            size: size(2.0 * hx, 2.0 * hy, 0.04),
            color: color(0.2, 0.45, 0.8, 0.9),
        }],
        ..Default::default()
    }];
    let limb_color = color(0.85, 0.85, 0.88, 1.0);
    for leg in robot.legs() {
        let zero = leg.link_transforms(&[0.0; 3]);
        for k in 0..3 {
            let end = if k == 2 {
                leg.foot_in_tibia() * TIBIA_CYLINDER_FRACTION
            } else {
                zero[k + 1].translation.vector
            };
            let mut e = SceneEntity {
                timestamp: Some(timestamp(0.0)),
                frame_id: link_name(leg.id, k),
                id: link_name(leg.id, k),
                frame_locked: true,
                cylinders: limb(&end, LIMB_RADIUS_M, limb_color).into_iter().collect(),
                ..Default::default()
            };
            if k == 2 {
                e.spheres.push(SpherePrimitive {
                    pose: pose(leg.foot_in_tibia(), UnitQuaternion::identity()),
                    size: size(
                        2.0 * FOOT_RADIUS_M,
                        2.0 * FOOT_RADIUS_M,
                        2.0 * FOOT_RADIUS_M,
                    ),
                    color: color(0.1, 0.1, 0.1, 1.0),
                });
            }
            entities.push(e);
        }
    }
    if let Some(c) = camera {
        entities.push(camera_frustum(c, -robot.standing_height));
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

/// A camera frame as a JPEG `foxglove.CompressedImage`; `jpeg` is reused between calls.
pub fn camera_image(frame: &ImageFrame, jpeg: &mut Vec<u8>) -> Option<CompressedImage> {
    let (w, h) = (frame.width as usize, frame.height as usize);
    // The encoder asserts these; a frame that breaks them is no image.
    if w == 0 || h == 0 || w > 65_535 || h > 65_535 || frame.rgb.len() != 3 * w * h {
        return None;
    }
    jpeg.clear();
    let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut *jpeg, 85);
    image::ImageEncoder::write_image(
        enc,
        &frame.rgb,
        frame.width,
        frame.height,
        image::ExtendedColorType::Rgb8,
    )
    .ok()?;
    Some(CompressedImage {
        timestamp: Some(timestamp(frame.time_s)),
        frame_id: CAMERA_FRAME.into(),
        data: jpeg.clone().into(),
        format: "jpeg".into(),
    })
}

/// The goal points of one frame (input image px) as points on the camera image: green, or
/// orange when the frame shows a crossroad.
pub fn goal_annotations(time_s: f64, goals: &[[f64; 2]], crossroad: bool) -> ImageAnnotations {
    let col = if crossroad {
        color(1.0, 0.55, 0.0, 1.0)
    } else {
        color(0.1, 0.9, 0.2, 1.0)
    };
    ImageAnnotations {
        points: vec![PointsAnnotation {
            timestamp: Some(timestamp(time_s)),
            r#type: 1, // POINTS
            points: goals.iter().map(|g| Point2 { x: g[0], y: g[1] }).collect(),
            outline_color: col,
            fill_color: col,
            thickness: 6.0,
            ..Default::default()
        }],
        ..Default::default()
    }
}

/// A mission event as a `foxglove.Log` line (INFO, or WARN when the mission stopped).
pub fn log_line(time_s: f64, message: String, warn: bool) -> Log {
    Log {
        timestamp: Some(timestamp(time_s)),
        level: if warn { 3 } else { 2 },
        message,
        name: "mission".into(),
        file: String::new(),
        line: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_of_the_wrong_size_is_no_image_and_a_right_one_is_a_jpeg() {
        let mut jpeg = Vec::new();
        let mut f = ImageFrame::new(16, 8);
        assert!(camera_image(&f, &mut jpeg).is_some_and(|i| i.data.starts_with(&[0xff, 0xd8])));
        f.rgb.truncate(10);
        assert!(camera_image(&f, &mut jpeg).is_none());
        assert!(camera_image(&ImageFrame::new(0, 0), &mut jpeg).is_none());
    }

    #[test]
    fn the_frustum_ends_where_the_image_corners_see_the_floor() {
        // A camera 0.1 m up, looking straight down: its corners' rays meet the floor at
        // (corner − centre) / focal × height, by similar triangles. The image's corners are
        // its outer pixels' outer edges, half a pixel beyond their centres (u = −0.5 and
        // 99.5, v = −0.5 and 49.5), the principal point at (50, 25).
        let cam = PinholeCamera::looking_down(
            100,
            50,
            200.0,
            V3::new(0.0, 0.0, 0.1),
            std::f64::consts::FRAC_PI_2,
        );
        let e = camera_frustum(&cam, 0.0);
        let foot = &e.lines[1].points;
        assert_eq!(foot.len(), 4);
        // Looking down, image right is body −y and image down is body −x.
        let mut expected: Vec<(f64, f64)> =
            [(-0.5, -0.5), (99.5, -0.5), (99.5, 49.5), (-0.5, 49.5)]
                .iter()
                .map(|&(u, v): &(f64, f64)| (-(v - 25.0) / 200.0 * 0.1, -(u - 50.0) / 200.0 * 0.1))
                .collect();
        for q in foot {
            assert!(q.z.abs() < 1e-12);
            let k = expected
                .iter()
                .position(|&(x, y)| (q.x - x).abs() < 1e-9 && (q.y - y).abs() < 1e-9)
                .unwrap_or_else(|| panic!("{q:?} is no corner of {expected:?}"));
            expected.remove(k);
        }
        let rays = &e.lines[0].points;
        assert_eq!(rays.len(), 8);
        assert!(rays.iter().step_by(2).all(|o| (o.z - 0.1).abs() < 1e-12));
    }
}
