//! The course's terrain as rapier colliders: the floor (with holes cut where a hump field
//! replaces it), ramps, blocks, steps and hump fields (see `hexapod_nav::TerrainConfig`).

use hexapod_nav::{BlockConfig, HumpsConfig, RampConfig, StepsConfig, TerrainConfig};
use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::prelude::{ColliderBuilder, ColliderSet, InteractionGroups};

/// Half extent of the floor, m: far beyond any course.
pub const FLOOR_HALF_EXTENT_M: f64 = 100.0;
/// Thickness of the floor slab and of the solid under a hump field, m.
const SLAB_M: f64 = 1.0;

fn v(x: f64, y: f64, z: f64) -> Vector {
    Vector::new(x as f32, y as f32, z as f32)
}

/// A pose on the floor: translation `(x, y, z)` and a yaw.
fn yawed(x: f64, y: f64, z: f64, yaw: f64) -> Pose {
    Pose::from_parts(v(x, y, z), Rotation::from_rotation_z(yaw as f32))
}

/// Build the floor at `floor_z` and every terrain piece into `colliders` as fixed colliders
/// (no body) with the given friction and collision groups.
pub fn build(
    terrain: &[TerrainConfig],
    floor_z: f64,
    friction: f64,
    groups: InteractionGroups,
    colliders: &mut ColliderSet,
) {
    let mut add = |b: ColliderBuilder| {
        colliders.insert(b.friction(friction as f32).collision_groups(groups));
    };
    let holes: Vec<[f64; 4]> = terrain
        .iter()
        .filter_map(|t| match t {
            TerrainConfig::Humps(h) => Some(rect(h)),
            _ => None,
        })
        .collect();
    for [x0, x1, y0, y1] in floor_rectangles(&holes) {
        add(ColliderBuilder::cuboid(
            ((x1 - x0) / 2.0) as f32,
            ((y1 - y0) / 2.0) as f32,
            (SLAB_M / 2.0) as f32,
        )
        .position(yawed(
            (x0 + x1) / 2.0,
            (y0 + y1) / 2.0,
            floor_z - SLAB_M / 2.0,
            0.0,
        )));
    }
    for t in terrain {
        match t {
            TerrainConfig::Ramp(r) => {
                if let Some(b) = ramp(r, floor_z) {
                    add(b);
                }
            }
            TerrainConfig::Block(b) => add(block(b, floor_z)),
            TerrainConfig::Steps(s) => {
                for b in steps(s) {
                    add(block(&b, floor_z));
                }
            }
            TerrainConfig::Humps(h) => {
                if let Some(b) = humps(h, floor_z) {
                    add(b);
                }
            }
        }
    }
}

/// `[x0, x1, y0, y1]` of a hump field.
fn rect(h: &HumpsConfig) -> [f64; 4] {
    [
        h.center[0] - h.size_m[0] / 2.0,
        h.center[0] + h.size_m[0] / 2.0,
        h.center[1] - h.size_m[1] / 2.0,
        h.center[1] + h.size_m[1] / 2.0,
    ]
}

/// The floor square minus the holes, as axis-aligned rectangles `[x0, x1, y0, y1]`: strips
/// between the holes' x edges, each split around the holes that span it.
pub fn floor_rectangles(holes: &[[f64; 4]]) -> Vec<[f64; 4]> {
    let e = FLOOR_HALF_EXTENT_M;
    let mut xs: Vec<f64> = vec![-e, e];
    for h in holes {
        xs.push(h[0].clamp(-e, e));
        xs.push(h[1].clamp(-e, e));
    }
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let mut out = Vec::new();
    for w in xs.windows(2) {
        let (xa, xb) = (w[0], w[1]);
        if xb - xa < 1e-9 {
            continue;
        }
        let xm = (xa + xb) / 2.0;
        let mut cover: Vec<(f64, f64)> = holes
            .iter()
            .filter(|h| h[0] < xm && xm < h[1])
            .map(|h| (h[2], h[3]))
            .collect();
        cover.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut y = -e;
        for (y0, y1) in cover {
            if y0 > y {
                out.push([xa, xb, y, y0]);
            }
            y = y.max(y1);
        }
        if y < e {
            out.push([xa, xb, y, e]);
        }
    }
    out
}

/// A ramp as the convex hull of its eight corners (solid down to the floor).
fn ramp(r: &RampConfig, floor_z: f64) -> Option<ColliderBuilder> {
    let (s, c) = r.heading_rad.sin_cos();
    let z0 = r.base_z_m;
    let z1 = r.base_z_m + r.length_m * r.slope_rad.tan();
    let mut pts = Vec::with_capacity(8);
    for (along, top) in [(0.0, z0), (r.length_m, z1)] {
        for side in [-r.width_m / 2.0, r.width_m / 2.0] {
            let x = r.start[0] + c * along - s * side;
            let y = r.start[1] + s * along + c * side;
            pts.push(v(x, y, floor_z));
            pts.push(v(x, y, floor_z + top.max(1e-4)));
        }
    }
    ColliderBuilder::convex_hull(&pts)
}

fn block(b: &BlockConfig, floor_z: f64) -> ColliderBuilder {
    ColliderBuilder::cuboid(
        (b.size_m[0] / 2.0) as f32,
        (b.size_m[1] / 2.0) as f32,
        (b.height_m / 2.0) as f32,
    )
    .position(yawed(
        b.center[0],
        b.center[1],
        floor_z + b.height_m / 2.0,
        b.heading_rad,
    ))
}

/// The treads of a flight of steps as blocks (a tread at or below the floor is left out).
pub fn steps(s: &StepsConfig) -> Vec<BlockConfig> {
    let (sn, cs) = s.heading_rad.sin_cos();
    (0..s.count)
        .filter_map(|i| {
            let top = s.base_z_m + f64::from(i + 1) * s.rise_m;
            let along = (f64::from(i) + 0.5) * s.run_m;
            (top > 1e-6).then(|| BlockConfig {
                center: [s.start[0] + cs * along, s.start[1] + sn * along],
                size_m: [s.run_m, s.width_m],
                heading_rad: s.heading_rad,
                height_m: top,
            })
        })
        .collect()
}

/// A hump field as a triangle mesh on a `cell_m` grid (its holes are dips in the surface; the
/// floor slab is cut away under the field).
fn humps(h: &HumpsConfig, floor_z: f64) -> Option<ColliderBuilder> {
    let nx = (h.size_m[0] / h.cell_m).ceil().max(1.0) as usize;
    let ny = (h.size_m[1] / h.cell_m).ceil().max(1.0) as usize;
    let [x0, _, y0, _] = rect(h);
    let (dx, dy) = (h.size_m[0] / nx as f64, h.size_m[1] / ny as f64);
    let mut vertices = Vec::with_capacity((nx + 1) * (ny + 1));
    for j in 0..=ny {
        for i in 0..=nx {
            let (x, y) = (x0 + i as f64 * dx, y0 + j as f64 * dy);
            let z = h.height_at(x - h.center[0], y - h.center[1]);
            vertices.push(v(x, y, floor_z + z));
        }
    }
    let id = |i: usize, j: usize| (j * (nx + 1) + i) as u32;
    let mut indices = Vec::with_capacity(2 * nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            // Counter-clockwise seen from above: normals up.
            indices.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            indices.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    ColliderBuilder::trimesh(vertices, indices).ok()
}

/// Height of the terrain surface at `(x, y)` above `floor_z` (0 on the bare floor): the
/// highest piece under the point. For tests and reports.
pub fn height_at(terrain: &[TerrainConfig], x: f64, y: f64) -> f64 {
    let local = |start: [f64; 2], heading: f64| {
        let (s, c) = heading.sin_cos();
        let (px, py) = (x - start[0], y - start[1]);
        (c * px + s * py, -s * px + c * py)
    };
    let in_block = |b: &BlockConfig| {
        let (a, side) = local(b.center, b.heading_rad);
        (a.abs() <= b.size_m[0] / 2.0 && side.abs() <= b.size_m[1] / 2.0).then_some(b.height_m)
    };
    let mut best: Option<f64> = None;
    let mut take = |h: Option<f64>| {
        if let Some(h) = h {
            best = Some(best.map_or(h, |b: f64| b.max(h)));
        }
    };
    for t in terrain {
        match t {
            TerrainConfig::Ramp(r) => {
                let (a, side) = local(r.start, r.heading_rad);
                take(
                    ((0.0..=r.length_m).contains(&a) && side.abs() <= r.width_m / 2.0)
                        .then(|| r.base_z_m + a * r.slope_rad.tan()),
                );
            }
            TerrainConfig::Block(b) => take(in_block(b)),
            TerrainConfig::Steps(s) => steps(s).iter().for_each(|b| take(in_block(b))),
            TerrainConfig::Humps(h) => {
                let [x0, x1, y0, y1] = rect(h);
                take(
                    (x0 <= x && x <= x1 && y0 <= y && y <= y1)
                        .then(|| h.height_at(x - h.center[0], y - h.center[1])),
                );
            }
        }
    }
    best.unwrap_or(0.0)
}
