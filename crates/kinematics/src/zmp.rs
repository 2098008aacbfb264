//! Zero-moment point, support polygon and stability margin (seed §9, eqs. 9.4–9.5).

use nalgebra::{Vector2, Vector3};

/// Centre of mass of one body with its world-frame acceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassPoint {
    pub mass: f64,
    pub position: Vector3<f64>,
    pub accel: Vector3<f64>,
}

/// ZMP on the floor plane `z = floor_z` (eqs. 9.4–9.5, without the bodies' rotational inertia
/// terms, as the seed does):
/// `x_zmp = Σ mᵢ (xᵢ (z̈ᵢ + g) − (zᵢ − z_floor) ẍᵢ) / Σ mᵢ (z̈ᵢ + g)`, likewise y.
///
/// `None` when the bodies' total vertical load `Σ mᵢ (z̈ᵢ + g)` is not positive (free fall or
/// being pulled up): there is then no point of the floor with zero moment.
pub fn zmp(bodies: &[MassPoint], gravity: f64, floor_z: f64) -> Option<Vector2<f64>> {
    let mut sums = ZmpSums::default();
    for b in bodies {
        sums.add(b, gravity, floor_z);
    }
    sums.point(gravity)
}

/// The sums [`zmp`] is the ratio of, for accumulating bodies in any grouping (a simulator
/// adds its links in vector lanes): the moments `Σ mᵢ (xᵢ (z̈ᵢ + g) − (zᵢ − z_floor) ẍᵢ)`
/// (and y), the vertical load `Σ mᵢ (z̈ᵢ + g)` and the total mass.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ZmpSums {
    pub moment_x: f64,
    pub moment_y: f64,
    pub load: f64,
    pub mass: f64,
}

impl ZmpSums {
    /// Add one body.
    pub fn add(&mut self, b: &MassPoint, gravity: f64, floor_z: f64) {
        let load = b.mass * (b.accel.z + gravity);
        let h = b.position.z - floor_z;
        self.moment_x += b.position.x * load - b.mass * h * b.accel.x;
        self.moment_y += b.position.y * load - b.mass * h * b.accel.y;
        self.load += load;
        self.mass += b.mass;
    }

    /// The ZMP, `None` without a positive vertical load.
    pub fn point(&self, gravity: f64) -> Option<Vector2<f64>> {
        let den = self.load;
        if den.is_nan() || den <= 1e-9 * self.mass.max(1e-12) * gravity.abs().max(1.0) {
            return None;
        }
        Some(Vector2::new(self.moment_x / den, self.moment_y / den))
    }
}

/// Convex hull of up to six foot contacts, counter-clockwise, without allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupportPolygon {
    vertices: [Vector2<f64>; 6],
    len: usize,
}

fn cross(o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
}

impl SupportPolygon {
    /// Convex hull (Andrew's monotone chain) of the given contact points; at most the first six
    /// are used. Collinear and repeated points are dropped, so one foot gives a point and two
    /// give a segment.
    pub fn from_points(points: &[Vector2<f64>]) -> Self {
        let mut p = [Vector2::zeros(); 6];
        let n = points.len().min(6);
        p[..n].copy_from_slice(&points[..n]);
        let pts = &mut p[..n];
        pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        let mut hull = [Vector2::zeros(); 12];
        let mut k = 0usize;
        const EPS: f64 = 1e-12;
        for pt in pts.iter() {
            while k >= 2 && cross(&hull[k - 2], &hull[k - 1], pt) <= EPS {
                k -= 1;
            }
            hull[k] = *pt;
            k += 1;
        }
        let lower = k + 1;
        for pt in pts.iter().rev().skip(1) {
            while k >= lower && cross(&hull[k - 2], &hull[k - 1], pt) <= EPS {
                k -= 1;
            }
            hull[k] = *pt;
            k += 1;
        }
        // The last point repeats the first (for n ≥ 2).
        let len = if n >= 2 { k - 1 } else { n };
        let mut vertices = [Vector2::zeros(); 6];
        // Remove coincident points (a hull of two identical points is one point).
        let mut m = 0;
        for v in &hull[..len] {
            if m == 0 || (v - vertices[m - 1]).norm() > 1e-12 {
                vertices[m] = *v;
                m += 1;
            }
        }
        if m > 1 && (vertices[m - 1] - vertices[0]).norm() <= 1e-12 {
            m -= 1;
        }
        Self { vertices, len: m }
    }

    pub fn vertices(&self) -> &[Vector2<f64>] {
        &self.vertices[..self.len]
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Signed distance from `p` to the polygon's boundary: positive inside, negative outside
    /// (§19.1.1). A support of one or two feet has no interior, so its margin is minus the
    /// distance to the point or segment (zero at best). `None` without any contact.
    pub fn stability_margin(&self, p: &Vector2<f64>) -> Option<f64> {
        let v = self.vertices();
        match v.len() {
            0 => None,
            1 => Some(-(p - v[0]).norm()),
            2 => Some(-segment_distance(p, &v[0], &v[1])),
            n => {
                let mut dmin = f64::INFINITY;
                let mut inside = true;
                for i in 0..n {
                    let (a, b) = (&v[i], &v[(i + 1) % n]);
                    dmin = dmin.min(segment_distance(p, a, b));
                    if cross(a, b, p) < 0.0 {
                        inside = false;
                    }
                }
                Some(if inside { dmin } else { -dmin })
            }
        }
    }
}

fn segment_distance(p: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}
