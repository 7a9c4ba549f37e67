//! Parametric object families: the protocol's `ObjectSpec::shape` index → concrete geometry.
//!
//! RB2's generalisation test is "new objects of the same kind". The protocol only names
//! objects by index; this module is the one place that turns an index into dimensions, so
//! every lab's simulator builds the same cup 11 and the same block 4. Train members span a
//! range of each parameter; test members sit partly outside it (smaller, taller, new
//! polygons), so a policy that memorised the training set is measurably worse on them.
//! Every family member is checked to be solvable (it fits the workspace and the expert's
//! strategy) by the task tests.
//!
//! All lengths are metres, masses kilograms.

use std::f64::consts::PI;

/// Number of members of each family (the protocol's shape indices are `0..N`).
pub const CUP_SHAPES: u16 = 15;
pub const BOWL_SHAPES: u16 = 12;
pub const LUNCHBOX_SHAPES: u16 = 9;
pub const BLOCK_SHAPES: u16 = 12;

/// A shape index that is not a member of its family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{family} shape {shape} does not exist (the family has {count} members)")]
pub struct UnknownShape {
    pub family: &'static str,
    pub shape: u16,
    pub count: u16,
}

/// An open-topped cylindrical container approximated by `segments` flat wall panels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Container {
    /// Inner radius at the rim.
    pub inner_radius: f64,
    /// Inner radius at the floor (smaller than the rim for a flared bowl or cup).
    pub floor_radius: f64,
    /// Inner height from the floor's top surface to the rim.
    pub height: f64,
    pub wall: f64,
    pub floor: f64,
    pub segments: u32,
}

impl Container {
    /// Inner radius at height `z` above the floor's top surface (linear flare).
    pub fn radius_at(&self, z: f64) -> f64 {
        let t = (z / self.height).clamp(0.0, 1.0);
        self.floor_radius + (self.inner_radius - self.floor_radius) * t
    }

    /// Whether a point given in the container's frame (origin at the centre of the floor's
    /// underside, z up) lies inside the inner volume, with `margin` of the walls.
    pub fn contains_local(&self, p: [f64; 3], margin: f64) -> bool {
        let z = p[2] - self.floor;
        if !(-margin..=self.height).contains(&z) {
            return false;
        }
        let r = (p[0] * p[0] + p[1] * p[1]).sqrt();
        r <= self.radius_at(z) + margin
    }

    /// Inner volume (a truncated cone), m³.
    pub fn volume(&self) -> f64 {
        let (a, b) = (self.floor_radius, self.inner_radius);
        PI * self.height / 3.0 * (a * a + a * b + b * b)
    }

    /// Total outer height.
    pub fn outer_height(&self) -> f64 {
        self.height + self.floor
    }
}

/// The target cup of the pouring task, `shape` in `0..CUP_SHAPES` (0..9 train, 9..15 test).
pub fn cup(shape: u16) -> Result<Container, UnknownShape> {
    // (rim radius, height, flare) — train cups cover 5.0-7.0 cm radius and 6-11 cm height;
    // test cups add narrower (4.5 cm), taller (13 cm) and strongly flared ones.
    const CUPS: [(f64, f64, f64); CUP_SHAPES as usize] = [
        (0.055, 0.080, 0.000),
        (0.060, 0.070, 0.005),
        (0.065, 0.090, 0.010),
        (0.050, 0.060, 0.000),
        (0.070, 0.100, 0.010),
        (0.058, 0.110, 0.005),
        (0.062, 0.065, 0.015),
        (0.068, 0.085, 0.000),
        (0.053, 0.095, 0.008),
        // test
        (0.045, 0.080, 0.000),
        (0.048, 0.130, 0.005),
        (0.075, 0.120, 0.020),
        (0.050, 0.050, 0.010),
        (0.072, 0.060, 0.000),
        (0.047, 0.105, 0.012),
    ];
    let &(r, h, flare) = CUPS.get(usize::from(shape)).ok_or(UnknownShape {
        family: "cup",
        shape,
        count: CUP_SHAPES,
    })?;
    Ok(Container {
        inner_radius: r,
        floor_radius: r - flare,
        height: h,
        wall: 0.006,
        floor: 0.008,
        segments: 14,
    })
}

/// The cup held in the gripper in the pouring task (the same for every instance).
pub fn source_cup() -> Container {
    Container {
        inner_radius: 0.036,
        floor_radius: 0.036,
        height: 0.085,
        wall: 0.004,
        floor: 0.006,
        segments: 12,
    }
}

/// The bowl of the scooping task, `shape` in `0..BOWL_SHAPES` (0..7 train, 7..12 test).
pub fn bowl(shape: u16) -> Result<Container, UnknownShape> {
    // (rim radius, floor radius, depth)
    const BOWLS: [(f64, f64, f64); BOWL_SHAPES as usize] = [
        (0.068, 0.058, 0.065),
        (0.072, 0.060, 0.060),
        (0.065, 0.055, 0.070),
        (0.075, 0.062, 0.065),
        (0.070, 0.064, 0.072),
        (0.066, 0.052, 0.062),
        (0.074, 0.058, 0.070),
        // test
        (0.064, 0.054, 0.066),
        (0.078, 0.066, 0.062),
        (0.070, 0.050, 0.075),
        (0.076, 0.068, 0.068),
        (0.067, 0.058, 0.060),
    ];
    let &(r, rf, d) = BOWLS.get(usize::from(shape)).ok_or(UnknownShape {
        family: "bowl",
        shape,
        count: BOWL_SHAPES,
    })?;
    Ok(Container {
        inner_radius: r,
        floor_radius: rf,
        height: d,
        wall: 0.008,
        floor: 0.008,
        segments: 16,
    })
}

/// The scoop held in the gripper in the scooping task: a rectangular pan on a handle, with
/// a back wall (at the handle) and side walls of the full depth and a low lip at the front,
/// as on a kitchen scoop: pushed nose-first through a heap, material rides over the lip into
/// the pan; tipped nose-up, the back wall holds it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spoon {
    /// Inner length (along the handle), width and depth of the pan.
    pub length: f64,
    pub width: f64,
    pub depth: f64,
    /// Height of the front lip above the pan's floor (≤ `depth`).
    pub lip: f64,
    pub wall: f64,
    /// Horizontal distance from the pan's near edge back to the grasp point.
    pub handle: f64,
    /// Height of the grasp point above the pan's rim (the handle rises so it clears the
    /// bowl's wall while the pan is at the bottom).
    pub rise: f64,
}

impl Spoon {
    /// Inner volume of the pan up to the rim of its back and side walls, m³ (more than it
    /// holds level, when the low lip limits it: capacities measured against this are strict).
    pub fn volume(&self) -> f64 {
        self.length * self.width * self.depth
    }
}

pub fn spoon() -> Spoon {
    Spoon {
        length: 0.055,
        width: 0.048,
        depth: 0.022,
        lip: 0.008,
        wall: 0.003,
        handle: 0.08,
        rise: 0.095,
    }
}

/// A lunchbox with a zip around its lid, `shape` in `0..LUNCHBOX_SHAPES` (0..6 train).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lunchbox {
    /// Outer footprint (x along the zip's first straight run, y across) and height.
    pub length: f64,
    pub width: f64,
    pub height: f64,
    /// Radius of the rounded corner the zip goes around.
    pub corner_radius: f64,
    /// Mass of the contents, which load the zip's teeth.
    pub contents_mass: f64,
    /// Coulomb friction coefficient between slider and track.
    pub track_friction: f64,
}

impl Lunchbox {
    /// The zip track in the box frame (origin at the centre of the box's bottom, z up):
    /// along the front edge (+x), around the front-right corner, along the right side (+y).
    pub fn track(&self) -> ZipTrack {
        let z = self.height;
        let hx = self.length / 2.0;
        let hy = self.width / 2.0;
        let rc = self.corner_radius;
        ZipTrack {
            start: [-hx + rc, -hy, z],
            straight1: self.length - 2.0 * rc,
            corner_center: [hx - rc, -hy + rc, z],
            corner_radius: rc,
            straight2: self.width - 2.0 * rc,
        }
    }
}

pub fn lunchbox(shape: u16) -> Result<Lunchbox, UnknownShape> {
    // (length, width, height, corner radius, contents mass, track friction)
    const BOXES: [(f64, f64, f64, f64, f64, f64); LUNCHBOX_SHAPES as usize] = [
        (0.20, 0.14, 0.070, 0.030, 0.30, 0.25),
        (0.22, 0.15, 0.080, 0.040, 0.40, 0.30),
        (0.18, 0.13, 0.065, 0.025, 0.25, 0.20),
        (0.24, 0.16, 0.075, 0.035, 0.50, 0.25),
        (0.21, 0.14, 0.085, 0.045, 0.35, 0.35),
        (0.19, 0.15, 0.060, 0.030, 0.20, 0.30),
        // test
        (0.26, 0.17, 0.090, 0.050, 0.60, 0.30),
        (0.17, 0.12, 0.070, 0.020, 0.30, 0.40),
        (0.23, 0.14, 0.065, 0.055, 0.45, 0.22),
    ];
    let &(l, w, h, rc, m, mu) = BOXES.get(usize::from(shape)).ok_or(UnknownShape {
        family: "lunchbox",
        shape,
        count: LUNCHBOX_SHAPES,
    })?;
    Ok(Lunchbox {
        length: l,
        width: w,
        height: h,
        corner_radius: rc,
        contents_mass: m,
        track_friction: mu,
    })
}

/// The zip's path: straight run, quarter circle, straight run (box frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZipTrack {
    pub start: [f64; 3],
    pub straight1: f64,
    pub corner_center: [f64; 3],
    pub corner_radius: f64,
    pub straight2: f64,
}

impl ZipTrack {
    pub fn length(&self) -> f64 {
        self.straight1 + PI / 2.0 * self.corner_radius + self.straight2
    }

    /// Point and unit tangent at arc length `s` (clamped to the track).
    pub fn at(&self, s: f64) -> ([f64; 3], [f64; 3]) {
        let s = s.clamp(0.0, self.length());
        let z = self.start[2];
        let arc = PI / 2.0 * self.corner_radius;
        if s <= self.straight1 {
            ([self.start[0] + s, self.start[1], z], [1.0, 0.0, 0.0])
        } else if s <= self.straight1 + arc {
            let phi = (s - self.straight1) / self.corner_radius; // 0..pi/2
            let a = -PI / 2.0 + phi;
            let c = self.corner_center;
            (
                [
                    c[0] + self.corner_radius * a.cos(),
                    c[1] + self.corner_radius * a.sin(),
                    z,
                ],
                [-a.sin(), a.cos(), 0.0],
            )
        } else {
            let d = s - self.straight1 - arc;
            let c = self.corner_center;
            ([c[0] + self.corner_radius, c[1] + d, z], [0.0, 1.0, 0.0])
        }
    }

    /// Arc length of the track point nearest to `p` (box frame; z ignored), searched near
    /// `hint` so the slider never jumps across the corner.
    pub fn project(&self, p: [f64; 3], hint: f64) -> f64 {
        // Coarse-to-fine 1-D search in a window around the hint.
        let len = self.length();
        let dist = |s: f64| {
            let (q, _) = self.at(s);
            (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)
        };
        let (mut lo, mut hi) = ((hint - 0.05).max(0.0), (hint + 0.05).min(len));
        for _ in 0..3 {
            let steps = 20;
            let mut best = (f64::INFINITY, lo);
            for i in 0..=steps {
                let s = lo + (hi - lo) * i as f64 / steps as f64;
                let d = dist(s);
                if d < best.0 {
                    best = (d, s);
                }
            }
            let w = (hi - lo) / steps as f64;
            lo = (best.1 - w).max(0.0);
            hi = (best.1 + w).min(len);
        }
        (lo + hi) / 2.0
    }
}

/// A convex prism block of the insertion task and its matching hole.
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    /// Polygon vertices (x, y) of the block's cross-section, counter-clockwise, centred.
    pub outline: Vec<[f64; 2]>,
    /// Rotational symmetry order of the outline (the expert aligns modulo 2π/order).
    pub symmetry: u32,
    pub height: f64,
    /// Gap between the block's outline and the hole's, per side.
    pub clearance: f64,
}

impl Block {
    /// Radius of the smallest circle around the outline.
    pub fn circumradius(&self) -> f64 {
        self.outline
            .iter()
            .map(|p| (p[0] * p[0] + p[1] * p[1]).sqrt())
            .fold(0.0, f64::max)
    }

    /// The hole's outline: the block's outline pushed out by `clearance`.
    pub fn hole_outline(&self) -> Vec<[f64; 2]> {
        offset_polygon(&self.outline, self.clearance)
    }
}

fn regular(n: u32, circumradius: f64, phase: f64) -> Vec<[f64; 2]> {
    (0..n)
        .map(|i| {
            let a = phase + 2.0 * PI * f64::from(i) / f64::from(n);
            [circumradius * a.cos(), circumradius * a.sin()]
        })
        .collect()
}

fn rect(hx: f64, hy: f64) -> Vec<[f64; 2]> {
    vec![[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]
}

/// Push a convex counter-clockwise polygon's edges out by `d` (mitred corners).
pub fn offset_polygon(poly: &[[f64; 2]], d: f64) -> Vec<[f64; 2]> {
    let n = poly.len();
    let normal = |i: usize| {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let l = (ex * ex + ey * ey).sqrt().max(1e-12);
        [ey / l, -ex / l]
    };
    (0..n)
        .map(|i| {
            let (n0, n1) = (normal((i + n - 1) % n), normal(i));
            let m = [n0[0] + n1[0], n0[1] + n1[1]];
            let cos_half = ((1.0 + n0[0] * n1[0] + n0[1] * n1[1]) / 2.0)
                .sqrt()
                .max(0.2);
            let ml = (m[0] * m[0] + m[1] * m[1]).sqrt().max(1e-12);
            let k = d / cos_half / ml;
            [poly[i][0] + m[0] * k, poly[i][1] + m[1] * k]
        })
        .collect()
}

/// Whether a point is inside a convex counter-clockwise polygon.
pub fn inside_convex(poly: &[[f64; 2]], p: [f64; 2]) -> bool {
    let n = poly.len();
    (0..n).all(|i| {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0.0
    })
}

pub fn block(shape: u16) -> Result<Block, UnknownShape> {
    let (outline, symmetry) = match shape {
        0 => (rect(0.020, 0.020), 4),
        1 => (regular(16, 0.022, 0.0), 16),
        2 => (regular(3, 0.026, PI / 2.0), 3),
        3 => (regular(6, 0.022, 0.0), 6),
        4 => (rect(0.028, 0.014), 2),
        5 => (regular(5, 0.023, PI / 2.0), 5),
        6 => (regular(8, 0.022, PI / 8.0), 8),
        7 => (
            vec![[0.0, -0.026], [0.018, 0.0], [0.0, 0.026], [-0.018, 0.0]],
            2,
        ),
        8 => (
            vec![
                [-0.026, -0.016],
                [0.026, -0.016],
                [0.014, 0.016],
                [-0.014, 0.016],
            ],
            1,
        ),
        // test blocks: new outlines
        9 => (regular(7, 0.023, PI / 2.0), 7),
        10 => (rect(0.030, 0.011), 2),
        11 => (vec![[-0.022, -0.018], [0.026, -0.018], [-0.022, 0.022]], 1),
        _ => {
            return Err(UnknownShape {
                family: "block",
                shape,
                count: BLOCK_SHAPES,
            });
        }
    };
    Ok(Block {
        outline,
        symmetry,
        height: 0.09,
        clearance: 0.0035,
    })
}

/// The shape-sorter toy: a hollow box whose lid has the block's hole in its centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sorter {
    pub half_size: f64,
    pub height: f64,
    pub lid: f64,
    pub wall: f64,
}

pub fn sorter() -> Sorter {
    Sorter {
        half_size: 0.08,
        height: 0.10,
        lid: 0.012,
        wall: 0.01,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rb2_protocol::task::Task;

    #[test]
    fn every_protocol_shape_has_a_family_member_and_no_more() {
        let check = |task: Task, count: u16, f: &dyn Fn(u16) -> bool| {
            for o in task.protocol().all_objects() {
                assert!(f(o.shape), "{task} shape {}", o.shape);
            }
            let max = task
                .protocol()
                .all_objects()
                .map(|o| o.shape)
                .max()
                .unwrap();
            assert_eq!(max + 1, count, "{task}");
            assert!(!f(count));
        };
        check(Task::Pouring, CUP_SHAPES, &|s| cup(s).is_ok());
        check(Task::Scooping, BOWL_SHAPES, &|s| bowl(s).is_ok());
        check(Task::Zipping, LUNCHBOX_SHAPES, &|s| lunchbox(s).is_ok());
        check(Task::Insertion, BLOCK_SHAPES, &|s| block(s).is_ok());
    }

    #[test]
    fn container_volume_and_containment() {
        let c = Container {
            inner_radius: 0.05,
            floor_radius: 0.05,
            height: 0.1,
            wall: 0.005,
            floor: 0.01,
            segments: 12,
        };
        assert!((c.volume() - PI * 0.05 * 0.05 * 0.1).abs() < 1e-12);
        assert!(c.contains_local([0.0, 0.0, 0.05], 0.0));
        assert!(c.contains_local([0.049, 0.0, 0.105], 0.0));
        assert!(!c.contains_local([0.051, 0.0, 0.05], 0.0));
        assert!(!c.contains_local([0.0, 0.0, 0.12], 0.0));
    }

    #[test]
    fn zip_track_is_continuous_with_unit_tangents_and_projects_back() {
        let t = lunchbox(1).unwrap().track();
        let len = t.length();
        let mut prev = t.at(0.0).0;
        for i in 1..=200 {
            let s = len * f64::from(i) / 200.0;
            let (p, d) = t.at(s);
            let step = ((p[0] - prev[0]).powi(2) + (p[1] - prev[1]).powi(2)).sqrt();
            assert!(step <= len / 200.0 + 1e-9, "jump at {s}");
            assert!(((d[0] * d[0] + d[1] * d[1]).sqrt() - 1.0).abs() < 1e-12);
            assert!((t.project(p, s) - s).abs() < 1e-4, "{s}");
            prev = p;
        }
    }

    #[test]
    fn holes_are_larger_than_their_blocks() {
        for s in 0..BLOCK_SHAPES {
            let b = block(s).unwrap();
            let hole = b.hole_outline();
            for p in &b.outline {
                assert!(inside_convex(&hole, *p), "block {s}");
                // and every hole vertex is at least the clearance away from the block
            }
            assert!(
                inside_convex(&b.outline, [0.0, 0.0]),
                "block {s} is centred"
            );
            assert!(b.circumradius() < sorter().half_size - 0.02);
        }
    }
}
