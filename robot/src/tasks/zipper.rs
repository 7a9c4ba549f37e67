//! The zip: a slider constrained to a curved track, pulled through a grip that can slip.
//!
//! rapier has no curve-following joint, and a chain of tiny slider bodies would be both slow
//! and stiff. The zip is therefore a 1-DoF constrained system integrated here, coupled to
//! rapier through forces: the slider sits at arc length `s` on the track; the gripper holds
//! the pull through a stiff spring (the fingers' grip compliance); the slider moves when the
//! spring's pull along the track overcomes the teeth's resistance (a base force plus the
//! load of the box's contents) and Coulomb friction from the pull's off-track component.
//! The slider is massless (quasi-static), which is exact at these masses (grams) and stable
//! at any step size. Above [`ZipParams::slip_force`] the grip lets go for good: a policy that
//! yanks the pull off the track, or drags it across the corner, ends the episode's progress.
//! The spring's reaction is applied to the hand, so the arm feels the zip.

use nalgebra::{Isometry3, Point3, Vector3};

use super::families::ZipTrack;

/// Physical parameters of one zip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZipParams {
    /// Grip stiffness between the finger anchor and the pull (N/m).
    pub grip_stiffness: f64,
    /// Grip force above which the pull slips out of the fingers (N).
    pub slip_force: f64,
    /// Resistance of the teeth, independent of the contents (N).
    pub base_resistance: f64,
    /// Resistance per newton of the contents' weight (the load on the teeth).
    pub load_factor: f64,
    pub contents_mass: f64,
    /// Coulomb coefficient of the slider against the track.
    pub track_friction: f64,
}

impl ZipParams {
    /// Total resistance before friction, N.
    pub fn resistance(&self) -> f64 {
        self.base_resistance + self.load_factor * self.contents_mass * 9.81
    }
}

/// State of the zip.
#[derive(Debug, Clone, PartialEq)]
pub struct Zipper {
    pub track: ZipTrack,
    /// The lunchbox's pose (the track is given in its frame).
    pub frame: Isometry3<f64>,
    pub params: ZipParams,
    /// Slider arc length along the track.
    pub s: f64,
    /// Whether the pull is still in the gripper.
    pub held: bool,
    /// The grip force of the last update (world frame, on the pull), N.
    pub last_force: Vector3<f64>,
    /// The largest grip force seen so far (N).
    pub peak_force: f64,
}

impl Zipper {
    pub fn new(track: ZipTrack, frame: Isometry3<f64>, params: ZipParams) -> Zipper {
        Zipper {
            track,
            frame,
            params,
            s: 0.0,
            held: true,
            last_force: Vector3::zeros(),
            peak_force: 0.0,
        }
    }

    /// World position of the slider (and the pull).
    pub fn pull_position(&self) -> Point3<f64> {
        let (p, _) = self.track.at(self.s);
        self.frame.transform_point(&Point3::new(p[0], p[1], p[2]))
    }

    /// World tangent of the track at the slider.
    pub fn tangent(&self) -> Vector3<f64> {
        let (_, t) = self.track.at(self.s);
        self.frame.transform_vector(&Vector3::new(t[0], t[1], t[2]))
    }

    /// Fraction of the track the slider has travelled.
    pub fn fraction(&self) -> f64 {
        super::metrics::zipped_fraction(self.s, self.track.length())
    }

    /// Advance the zip given the finger anchor's world position. Returns the force the pull
    /// exerts on the hand (zero once slipped).
    pub fn update(&mut self, anchor: &Point3<f64>) -> Vector3<f64> {
        if !self.held {
            self.last_force = Vector3::zeros();
            return self.last_force;
        }
        let k = self.params.grip_stiffness;
        let len = self.track.length();
        let resistance = self.params.resistance();
        // Quasi-static slider: the pull settles where the spring's tangential force balances
        // resistance + friction. A few fixed-point passes handle the curved part.
        for _ in 0..4 {
            let d = anchor - self.pull_position();
            let t = self.tangent();
            let ft = k * d.dot(&t);
            let normal = (k * d - ft * t).norm();
            let limit = resistance + self.params.track_friction * normal;
            if ft.abs() <= limit {
                break;
            }
            let ds = (ft.abs() - limit) / k * ft.signum();
            let next = (self.s + ds).clamp(0.0, len);
            if next == self.s {
                break;
            }
            self.s = next;
        }
        let force = k * (anchor - self.pull_position());
        self.peak_force = self.peak_force.max(force.norm());
        if force.norm() > self.params.slip_force || !force.norm().is_finite() {
            self.held = false;
            self.last_force = Vector3::zeros();
        } else {
            self.last_force = force;
        }
        -self.last_force
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tasks::families;
    use nalgebra::Translation3;

    fn zip() -> Zipper {
        let b = families::lunchbox(0).unwrap();
        Zipper::new(
            b.track(),
            Isometry3::from_parts(Translation3::new(0.5, 0.0, 0.0), Default::default()),
            ZipParams {
                grip_stiffness: 2000.0,
                slip_force: 15.0,
                base_resistance: 2.0,
                load_factor: 0.5,
                contents_mass: b.contents_mass,
                track_friction: b.track_friction,
            },
        )
    }

    #[test]
    fn a_gentle_pull_along_the_track_unzips_it() {
        let mut z = zip();
        let len = z.track.length();
        for i in 0..=400 {
            let s = (len + 0.02) * f64::from(i) / 400.0;
            let (p, _) = z.track.at(s);
            let a = z.frame.transform_point(&Point3::new(p[0], p[1], p[2]));
            let f = z.update(&a);
            assert!(f.norm() < 15.0);
        }
        assert!(z.held);
        assert!(z.fraction() > 0.97, "{}", z.fraction());
        assert!(z.peak_force >= z.params.resistance() * 0.99);
    }

    #[test]
    fn a_weak_pull_does_not_move_the_slider() {
        let mut z = zip();
        let start = z.pull_position();
        // 1 mm along the track: 2 N of spring force, less than the resistance.
        let f = z.update(&(start + Vector3::new(0.001, 0.0, 0.0)));
        assert_eq!(z.s, 0.0);
        assert!((f.norm() - 2.0).abs() < 1e-9);
    }

    #[test]
    fn yanking_the_pull_off_the_track_makes_it_slip() {
        let mut z = zip();
        let start = z.pull_position();
        z.update(&(start + Vector3::new(0.0, 0.0, 0.02)));
        assert!(!z.held);
        let before = z.s;
        let f = z.update(&(start + Vector3::new(0.1, 0.0, 0.0)));
        assert_eq!(f, Vector3::zeros());
        assert_eq!(z.s, before, "a slipped pull no longer moves the slider");
    }

    #[test]
    fn heavier_contents_need_more_force() {
        let mut light = zip();
        let mut heavy = zip();
        heavy.params.contents_mass = 2.0;
        let target = light.pull_position() + Vector3::new(0.004, 0.0, 0.0);
        light.update(&target);
        heavy.update(&target);
        assert!(light.s > heavy.s);
    }
}
