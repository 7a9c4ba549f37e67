//! The four task metrics as pure functions of a physical state.
//!
//! Kept apart from the scenes so each metric can be tested on constructed states (a grain
//! placed by hand inside or outside a cup) without running any physics, and so the real
//! robot backend can compute the same numbers from measured states (scale readings, a
//! tracked zipper pull). Every function returns a value in [0, 1].

use nalgebra::{Isometry3, Point3};

use super::families::{Container, Sorter, Spoon};

/// A grain's world position and mass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GrainState {
    pub position: [f64; 3],
    pub mass: f64,
}

fn local(frame: &Isometry3<f64>, p: [f64; 3]) -> [f64; 3] {
    let q = frame.inverse_transform_point(&Point3::new(p[0], p[1], p[2]));
    [q.x, q.y, q.z]
}

/// Pouring: mass of grains inside the target cup / the mass that started in the source cup.
///
/// `cup_frame` is the cup's pose (origin at the centre of its underside, z up). A grain
/// counts when its centre is inside the inner volume; `margin` (a grain radius) tolerates
/// grains resting against the wall panels.
pub fn poured_fraction(
    cup_frame: &Isometry3<f64>,
    cup: &Container,
    grains: &[GrainState],
    initial_mass: f64,
    margin: f64,
) -> f64 {
    if initial_mass <= 0.0 || !initial_mass.is_finite() {
        return 0.0;
    }
    let inside: f64 = grains
        .iter()
        .filter(|g| cup.contains_local(local(cup_frame, g.position), margin))
        .map(|g| g.mass)
        .sum();
    (inside / initial_mass).clamp(0.0, 1.0)
}

/// Whether a world point lies in the spoon's pan (spoon frame: x along the pan from its near
/// edge, y across, z up from the pan floor's top surface), up to `heap` above the rim.
pub fn in_spoon(spoon_frame: &Isometry3<f64>, spoon: &Spoon, p: [f64; 3], heap: f64) -> bool {
    let q = local(spoon_frame, p);
    (0.0..=spoon.length).contains(&q[0])
        && q[1].abs() <= spoon.width / 2.0
        && (0.0..=spoon.depth + heap).contains(&q[2])
}

/// Scooping: mass held in the spoon's pan / the pan's level capacity of this material, but
/// only once the pan is lifted clear of the bowl (`pan_height` above `bowl_rim_height`):
/// grains still in the bowl are not "scooped".
pub fn scooped_fraction(
    spoon_frame: &Isometry3<f64>,
    spoon: &Spoon,
    grains: &[GrainState],
    capacity_mass: f64,
    bowl_rim_height: f64,
    heap: f64,
) -> f64 {
    if capacity_mass <= 0.0 || !capacity_mass.is_finite() {
        return 0.0;
    }
    if spoon_frame.translation.vector.z < bowl_rim_height {
        return 0.0;
    }
    let held: f64 = grains
        .iter()
        .filter(|g| in_spoon(spoon_frame, spoon, g.position, heap))
        .map(|g| g.mass)
        .sum();
    (held / capacity_mass).clamp(0.0, 1.0)
}

/// Zipping: how far along its track the slider is, as a fraction of the track.
pub fn zipped_fraction(slider_s: f64, track_length: f64) -> f64 {
    if track_length <= 0.0 || !slider_s.is_finite() {
        return 0.0;
    }
    (slider_s / track_length).clamp(0.0, 1.0)
}

/// Insertion: 1 when the block's centre has passed below the lid into the sorter's closed
/// interior — reachable only through the hole — and 0 otherwise.
pub fn inserted(sorter_frame: &Isometry3<f64>, sorter: &Sorter, block_centre: [f64; 3]) -> f64 {
    let q = local(sorter_frame, block_centre);
    let inner = sorter.half_size - sorter.wall;
    let below_lid = q[2] < sorter.height - sorter.lid && q[2] > 0.0;
    if below_lid && q[0].abs() < inner && q[1].abs() < inner {
        1.0
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tasks::families;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    fn frame(x: f64, y: f64, z: f64, yaw: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        )
    }

    #[test]
    fn poured_fraction_counts_mass_inside_the_target_cup_only() {
        let cup = families::cup(0).unwrap();
        let f = frame(0.5, 0.1, 0.0, 0.0);
        let g = |x: f64, y: f64, z: f64, mass| GrainState {
            position: [x, y, z],
            mass,
        };
        let grains = [
            g(0.5, 0.1, 0.02, 0.001),        // inside, near the floor
            g(0.5 + 0.05, 0.1, 0.05, 0.002), // inside, near the wall
            g(0.5 + 0.07, 0.1, 0.02, 0.004), // outside the wall
            g(0.5, 0.1, 0.2, 0.008),         // above the rim
            g(0.5, 0.1, -0.01, 0.016),       // under the cup (on the table)
        ];
        let v = poured_fraction(&f, &cup, &grains, 0.010, 0.0);
        assert!((v - 0.3).abs() < 1e-12, "{v}");
        // Moving the cup moves what counts.
        let moved = frame(0.0, 0.0, 0.0, 0.0);
        assert_eq!(poured_fraction(&moved, &cup, &grains, 0.010, 0.0), 0.0);
        assert_eq!(poured_fraction(&f, &cup, &grains, 0.0, 0.0), 0.0);
        // Clamped when more arrives than started (cannot happen physically, guards input).
        assert_eq!(poured_fraction(&f, &cup, &grains, 0.001, 0.0), 1.0);
    }

    #[test]
    fn scooped_fraction_needs_the_spoon_lifted_clear_of_the_bowl() {
        let spoon = families::spoon();
        let pan = frame(0.5, 0.0, 0.15, 0.3);
        let into = |x: f64, y: f64, z: f64| {
            let p = pan.transform_point(&Point3::new(x, y, z));
            GrainState {
                position: [p.x, p.y, p.z],
                mass: 0.001,
            }
        };
        let grains = [
            into(0.01, 0.0, 0.005),
            into(0.05, 0.02, 0.01),
            into(0.075, 0.0, 0.005), // past the far wall
            into(0.03, 0.0, 0.05),   // far above the pan
        ];
        let v = scooped_fraction(&pan, &spoon, &grains, 0.004, 0.10, 0.006);
        assert!((v - 0.5).abs() < 1e-12, "{v}");
        let low = frame(0.5, 0.0, 0.05, 0.3);
        assert_eq!(
            scooped_fraction(&low, &spoon, &grains, 0.004, 0.10, 0.006),
            0.0
        );
        assert_eq!(
            scooped_fraction(&pan, &spoon, &grains, 0.001, 0.10, 0.006),
            1.0
        );
    }

    #[test]
    fn zipped_fraction_is_the_slider_position_along_the_track() {
        assert_eq!(zipped_fraction(0.1, 0.4), 0.25);
        assert_eq!(zipped_fraction(-0.01, 0.4), 0.0);
        assert_eq!(zipped_fraction(0.5, 0.4), 1.0);
        assert_eq!(zipped_fraction(f64::NAN, 0.4), 0.0);
        assert_eq!(zipped_fraction(0.1, 0.0), 0.0);
    }

    #[test]
    fn inserted_only_inside_the_closed_box_below_the_lid() {
        let s = families::sorter();
        let f = frame(0.55, -0.05, 0.0, 0.4);
        let at = |x: f64, y: f64, z: f64| {
            let p = f.transform_point(&Point3::new(x, y, z));
            [p.x, p.y, p.z]
        };
        assert_eq!(inserted(&f, &s, at(0.0, 0.0, 0.05)), 1.0);
        assert_eq!(inserted(&f, &s, at(0.03, -0.03, 0.02)), 1.0);
        assert_eq!(inserted(&f, &s, at(0.0, 0.0, s.height - s.lid / 2.0)), 0.0); // stuck in the hole
        assert_eq!(inserted(&f, &s, at(0.0, 0.0, 0.15)), 0.0); // above the lid
        assert_eq!(inserted(&f, &s, at(0.12, 0.0, 0.03)), 0.0); // beside the box
    }
}
