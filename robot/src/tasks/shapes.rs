//! Family geometry → rapier collider shapes (compounds of boxes and convex hulls).
//!
//! Containers are built from a floor disc and flat wall panels rather than triangle meshes:
//! convex primitives give rapier robust contacts with fast-moving small grains (a trimesh
//! wall lets grains tunnel), and they ray-cast cleanly for the renderer. Every function
//! returns shapes in the object's own frame (origin at the centre of its underside, z up).

use std::f64::consts::PI;

use rapier3d::prelude::{Pose, Rotation, SharedShape, Vector};

use super::families::{Block, Container, Lunchbox, Sorter, Spoon};

fn v(x: f64, y: f64, z: f64) -> Vector {
    Vector::new(x as f32, y as f32, z as f32)
}

fn pose(t: Vector, r: Rotation) -> Pose {
    Pose::from_parts(t, r)
}

/// A container: floor cylinder plus `segments` wall panels leaning out by the flare angle.
pub fn container(c: &Container) -> Vec<(Pose, SharedShape)> {
    let mut out = Vec::new();
    let outer_floor = c.floor_radius + c.wall;
    out.push((
        pose(
            v(0.0, 0.0, c.floor / 2.0),
            Rotation::from_rotation_x(PI as f32 / 2.0),
        ),
        SharedShape::cylinder((c.floor / 2.0) as f32, outer_floor as f32),
    ));
    let n = c.segments.max(6);
    let lean = ((c.inner_radius - c.floor_radius) / c.height).atan();
    let r_mid = (c.inner_radius + c.floor_radius) / 2.0 + c.wall / 2.0;
    let slant = c.height / lean.cos();
    // Panels overlap slightly at the seams so grains cannot slip between them.
    let half_w = c.inner_radius.max(c.floor_radius) * (PI / f64::from(n)).tan() + c.wall;
    for i in 0..n {
        let yaw = 2.0 * PI * f64::from(i) / f64::from(n);
        let centre = v(
            r_mid * yaw.cos(),
            r_mid * yaw.sin(),
            c.floor + c.height / 2.0,
        );
        // Panel local axes: x radial (thickness), y tangential (width), z up (height);
        // leaning out = rotate about the tangential axis.
        let rot = Rotation::from_rotation_z(yaw as f32) * Rotation::from_rotation_y(lean as f32);
        out.push((
            pose(centre, rot),
            SharedShape::cuboid(
                (c.wall / 2.0) as f32,
                half_w as f32,
                (slant / 2.0 + c.wall / 2.0) as f32,
            ),
        ));
    }
    out
}

/// The spoon: a handle along −x from the pan (grasped at its far end) and the open pan.
/// Frame: origin at the pan's near edge, on the pan floor's top surface.
pub fn spoon(s: &Spoon) -> Vec<(Pose, SharedShape)> {
    let (l, w, d, t) = (s.length, s.width, s.depth, s.wall);
    let id = Rotation::IDENTITY;
    vec![
        // floor
        (
            pose(v(l / 2.0, 0.0, -t / 2.0), id),
            SharedShape::cuboid(
                ((l + 2.0 * t) / 2.0) as f32,
                ((w + 2.0 * t) / 2.0) as f32,
                (t / 2.0) as f32,
            ),
        ),
        // front lip (low), back wall
        (
            pose(v(l + t / 2.0, 0.0, s.lip / 2.0), id),
            SharedShape::cuboid(
                (t / 2.0) as f32,
                ((w + 2.0 * t) / 2.0) as f32,
                (s.lip / 2.0) as f32,
            ),
        ),
        (
            pose(v(-t / 2.0, 0.0, d / 2.0), id),
            SharedShape::cuboid(
                (t / 2.0) as f32,
                ((w + 2.0 * t) / 2.0) as f32,
                (d / 2.0) as f32,
            ),
        ),
        // side walls
        (
            pose(v(l / 2.0, w / 2.0 + t / 2.0, d / 2.0), id),
            SharedShape::cuboid((l / 2.0) as f32, (t / 2.0) as f32, (d / 2.0) as f32),
        ),
        (
            pose(v(l / 2.0, -w / 2.0 - t / 2.0, d / 2.0), id),
            SharedShape::cuboid((l / 2.0) as f32, (t / 2.0) as f32, (d / 2.0) as f32),
        ),
        // handle, rising from the near wall's top to the grasp point
        (
            Pose::IDENTITY,
            SharedShape::capsule(v(-t, 0.0, d), v(-s.handle, 0.0, d + s.rise), 0.006),
        ),
    ]
}

/// The lunchbox body (a closed box; the zip runs around its top edge).
pub fn lunchbox(b: &Lunchbox) -> Vec<(Pose, SharedShape)> {
    vec![(
        pose(v(0.0, 0.0, b.height / 2.0), Rotation::IDENTITY),
        SharedShape::cuboid(
            (b.length / 2.0) as f32,
            (b.width / 2.0) as f32,
            (b.height / 2.0) as f32,
        ),
    )]
}

/// The block: a prism of its outline, centred on its own centre of mass.
pub fn block(b: &Block) -> Option<SharedShape> {
    let h = b.height / 2.0;
    let pts: Vec<Vector> = b
        .outline
        .iter()
        .flat_map(|p| [v(p[0], p[1], -h), v(p[0], p[1], h)])
        .collect();
    SharedShape::convex_hull(&pts)
}

/// The shape sorter: four walls, a floor, and a lid with `hole` cut out of its centre.
///
/// The lid is partitioned exactly into convex pieces by the rays from the centre through the
/// hole's vertices: piece i is bounded by hole edge i, the two rays, and the lid's square
/// outline, so the union is the square minus the hole with no gaps and no overlap.
pub fn sorter(s: &Sorter, hole: &[[f64; 2]]) -> Vec<(Pose, SharedShape)> {
    let (hs, h, t) = (s.half_size, s.height, s.wall);
    let id = Rotation::IDENTITY;
    let mut out = vec![
        (
            pose(v(0.0, 0.0, t / 2.0), id),
            SharedShape::cuboid(hs as f32, hs as f32, (t / 2.0) as f32),
        ),
        (
            pose(v(hs - t / 2.0, 0.0, h / 2.0), id),
            SharedShape::cuboid((t / 2.0) as f32, hs as f32, (h / 2.0) as f32),
        ),
        (
            pose(v(-hs + t / 2.0, 0.0, h / 2.0), id),
            SharedShape::cuboid((t / 2.0) as f32, hs as f32, (h / 2.0) as f32),
        ),
        (
            pose(v(0.0, hs - t / 2.0, h / 2.0), id),
            SharedShape::cuboid(hs as f32, (t / 2.0) as f32, (h / 2.0) as f32),
        ),
        (
            pose(v(0.0, -hs + t / 2.0, h / 2.0), id),
            SharedShape::cuboid(hs as f32, (t / 2.0) as f32, (h / 2.0) as f32),
        ),
    ];
    let (z0, z1) = (h - s.lid, h);
    for piece in lid_pieces(hs, hole) {
        let pts: Vec<Vector> = piece
            .iter()
            .flat_map(|p| [v(p[0], p[1], z0), v(p[0], p[1], z1)])
            .collect();
        if let Some(shape) = SharedShape::convex_hull(&pts) {
            out.push((Pose::IDENTITY, shape));
        }
    }
    out
}

/// The 2-D convex pieces of the square `[-hs, hs]²` minus the convex polygon `hole`.
pub fn lid_pieces(hs: f64, hole: &[[f64; 2]]) -> Vec<Vec<[f64; 2]>> {
    let n = hole.len();
    let exit = |p: [f64; 2]| {
        // Where the ray from the centre through p leaves the square.
        let k = hs / p[0].abs().max(p[1].abs()).max(1e-12);
        [p[0] * k, p[1] * k]
    };
    let angle = |p: [f64; 2]| p[1].atan2(p[0]);
    let corners = [[hs, hs], [-hs, hs], [-hs, -hs], [hs, -hs]];
    (0..n)
        .map(|i| {
            let (a, b) = (hole[i], hole[(i + 1) % n]);
            let (ea, eb) = (exit(a), exit(b));
            let (t0, mut t1) = (angle(a), angle(b));
            if t1 <= t0 {
                t1 += 2.0 * PI;
            }
            let mut pts = vec![a, b, eb];
            // Square corners strictly between the two rays, walked backwards from b to a.
            let mut between: Vec<(f64, [f64; 2])> = corners
                .iter()
                .filter_map(|&c| {
                    let mut tc = angle(c);
                    while tc <= t0 {
                        tc += 2.0 * PI;
                    }
                    (tc < t1).then_some((tc, c))
                })
                .collect();
            between.sort_by(|x, y| y.0.total_cmp(&x.0));
            pts.extend(between.into_iter().map(|(_, c)| c));
            pts.push(ea);
            // Built hole edge first, outward: clockwise; callers expect counter-clockwise.
            pts.reverse();
            pts
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tasks::families::{self, inside_convex};

    fn polygon_area(p: &[[f64; 2]]) -> f64 {
        let n = p.len();
        (0..n)
            .map(|i| {
                let (a, b) = (p[i], p[(i + 1) % n]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum::<f64>()
            / 2.0
    }

    #[test]
    fn lid_pieces_tile_the_square_minus_the_hole() {
        let hs = families::sorter().half_size;
        for shape in 0..families::BLOCK_SHAPES {
            let hole = families::block(shape).unwrap().hole_outline();
            let pieces = lid_pieces(hs, &hole);
            let total: f64 = pieces.iter().map(|p| polygon_area(p)).sum();
            let expect = 4.0 * hs * hs - polygon_area(&hole);
            assert!(
                (total - expect).abs() < 1e-9,
                "shape {shape}: {total} vs {expect}"
            );
            for p in &pieces {
                assert!(
                    polygon_area(p) > 0.0,
                    "shape {shape}: pieces are counter-clockwise"
                );
                // Points just inside the hole are in no piece.
                assert!(!inside_convex(p, [0.0, 0.0]));
            }
        }
    }

    #[test]
    fn shapes_build_for_every_family_member() {
        for s in 0..families::CUP_SHAPES {
            assert_eq!(container(&families::cup(s).unwrap()).len(), 15);
        }
        for s in 0..families::BLOCK_SHAPES {
            let b = families::block(s).unwrap();
            assert!(block(&b).is_some());
            assert!(sorter(&families::sorter(), &b.hole_outline()).len() >= 5 + 3);
        }
        assert_eq!(spoon(&families::spoon()).len(), 6);
    }
}
