//! Lab profiles: the system parameters θs that differ from one lab to the next.
//!
//! RB2's point is that absolute scores do not transfer between labs (a 20 % swing on the same
//! pouring experiment in two rooms), so the simulator makes the "room" explicit: camera pose
//! and intrinsics, lighting and colours, table and object friction, mass variation, actuation
//! latency and gain error, sensor noise. A lab runs every baseline under its own profile; an
//! `EvalRun` cites the profile by [`LabProfile::hash`], a BLAKE3 digest of a canonical text
//! rendering, so two peers agree on exactly which parameters produced a score.

use rand_chacha::ChaCha8Rng;
use rand_core::{RngCore, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::error::RobotError;

/// A pinhole camera looking at the workspace, in the robot base frame (z up).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraSpec {
    /// Camera centre (m).
    pub eye: [f64; 3],
    /// Point the optical axis passes through (m).
    pub target: [f64; 3],
    /// Approximate up direction of the image.
    pub up: [f64; 3],
    /// Vertical field of view (degrees); the focal length follows from the image height.
    pub fov_y_deg: f64,
}

/// A single directional light plus ambient term, and a per-channel white balance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Lighting {
    /// Direction the light travels (from the light towards the scene).
    pub direction: [f64; 3],
    /// Diffuse intensity of the directional light.
    pub intensity: f64,
    /// Ambient intensity.
    pub ambient: f64,
    /// Per-channel gain of the camera (white balance), multiplies every colour.
    pub tint: [f64; 3],
}

/// System parameters of one lab (DESIGN §9): everything about the room, none of the task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabProfile {
    pub name: String,
    pub camera: CameraSpec,
    pub lighting: Lighting,
    /// Colour of the table top (linear RGB in [0, 1]).
    pub table_colour: [f64; 3],
    /// Colour behind the scene where a ray hits nothing.
    pub background: [f64; 3],
    /// Coulomb friction coefficient of the table top.
    pub table_friction: f64,
    /// Multiplies the friction coefficient of every task object.
    pub object_friction_scale: f64,
    /// Multiplies the mass (density) of every task object.
    pub object_mass_scale: f64,
    /// Actions are applied this many control steps (1/30 s each) after they are sent.
    pub latency_steps: u32,
    /// Gain error of the joint controller (1.0 = nominal): multiplies its stiffness, and its
    /// damping by the square root (the damping ratio stays nominal, see `sim::ArmConfig`).
    pub gain_scale: f64,
    /// Standard deviation of the joint position reading noise (rad).
    pub joint_noise_std: f64,
    /// Standard deviation of the pixel noise (fraction of full scale).
    pub image_noise_std: f64,
}

/// Names of the built-in lab profiles.
pub const PROFILE_NAMES: [&str; 3] = ["lab-a", "lab-b", "lab-c"];

/// Name of the neutral profile ([`LabProfile::neutral`]), the reference room of studies.
pub const NEUTRAL: &str = "neutral";

impl LabProfile {
    /// Lab A: the reference room. Camera over the robot's right shoulder, bright diffuse
    /// light, a grey table, no latency, nominal gains, small noise.
    pub fn lab_a() -> LabProfile {
        LabProfile {
            name: "lab-a".into(),
            camera: CameraSpec {
                eye: [1.3, -0.6, 0.8],
                target: [0.5, 0.0, 0.12],
                up: [0.0, 0.0, 1.0],
                fov_y_deg: 55.0,
            },
            lighting: Lighting {
                direction: [-0.3, 0.2, -1.0],
                intensity: 0.8,
                ambient: 0.3,
                tint: [1.0, 1.0, 1.0],
            },
            table_colour: [0.55, 0.55, 0.52],
            background: [0.85, 0.87, 0.9],
            table_friction: 0.6,
            object_friction_scale: 1.0,
            object_mass_scale: 1.0,
            latency_steps: 0,
            gain_scale: 1.0,
            joint_noise_std: 1e-4,
            image_noise_std: 0.005,
        }
    }

    /// Lab B: a camera in front of the table on the other side, warmer and dimmer light,
    /// a wooden table with more friction, heavier and grippier objects, one step of latency
    /// and 15 % softer gains.
    pub fn lab_b() -> LabProfile {
        LabProfile {
            name: "lab-b".into(),
            camera: CameraSpec {
                eye: [1.25, 0.65, 0.65],
                target: [0.5, 0.0, 0.15],
                up: [0.0, 0.0, 1.0],
                fov_y_deg: 58.0,
            },
            lighting: Lighting {
                direction: [0.4, -0.5, -0.8],
                intensity: 0.6,
                ambient: 0.25,
                tint: [1.1, 0.95, 0.8],
            },
            table_colour: [0.6, 0.42, 0.25],
            background: [0.55, 0.5, 0.45],
            table_friction: 0.8,
            object_friction_scale: 1.25,
            object_mass_scale: 1.15,
            latency_steps: 1,
            gain_scale: 0.85,
            joint_noise_std: 5e-4,
            image_noise_std: 0.015,
        }
    }

    /// Lab C: a high, steep camera with a wide lens, cold light, a dark slippery table,
    /// lighter objects with less friction, two steps of latency, 20 % stiffer gains and the
    /// noisiest sensors.
    pub fn lab_c() -> LabProfile {
        LabProfile {
            name: "lab-c".into(),
            camera: CameraSpec {
                eye: [0.95, 0.0, 1.15],
                target: [0.55, 0.0, 0.05],
                up: [0.0, 0.0, 1.0],
                fov_y_deg: 60.0,
            },
            lighting: Lighting {
                direction: [0.0, 0.0, -1.0],
                intensity: 0.9,
                ambient: 0.15,
                tint: [0.85, 0.95, 1.15],
            },
            table_colour: [0.2, 0.22, 0.25],
            background: [0.3, 0.32, 0.35],
            table_friction: 0.35,
            object_friction_scale: 0.7,
            object_mass_scale: 0.85,
            latency_steps: 2,
            gain_scale: 1.2,
            joint_noise_std: 1e-3,
            image_noise_std: 0.03,
        }
    }

    /// The neutral room: no lab's and every lab's. What `rb2 study validity` takes as the
    /// ground truth a method's "true" score is measured under, with many episodes.
    ///
    /// *Neutral* means the identity where a parameter has one, and otherwise the mean of the
    /// three built-in labs (so no lab is the reference, and each lab is a shift away from it):
    /// - identity: white balance (tint 1, 1, 1), object friction and mass scales 1, nominal
    ///   joint gains (1), no actuation latency, no joint or pixel noise;
    /// - mean of lab A, B and C: the camera (eye, target, up, field of view), the light's
    ///   direction, intensity and ambient term, the table and background colours and the table
    ///   friction.
    ///
    /// It is computed from [`Self::lab_a`], [`Self::lab_b`] and [`Self::lab_c`], so it
    /// follows them if they change (and so does its hash).
    pub fn neutral() -> LabProfile {
        let labs = [Self::lab_a(), Self::lab_b(), Self::lab_c()];
        let mean = |f: &dyn Fn(&LabProfile) -> f64| labs.iter().map(f).sum::<f64>() / 3.0;
        let mean3 = |f: &dyn Fn(&LabProfile) -> [f64; 3]| {
            std::array::from_fn(|i| mean(&|p: &LabProfile| f(p)[i]))
        };
        LabProfile {
            name: NEUTRAL.into(),
            camera: CameraSpec {
                eye: mean3(&|p| p.camera.eye),
                target: mean3(&|p| p.camera.target),
                up: mean3(&|p| p.camera.up),
                fov_y_deg: mean(&|p| p.camera.fov_y_deg),
            },
            lighting: Lighting {
                direction: mean3(&|p| p.lighting.direction),
                intensity: mean(&|p| p.lighting.intensity),
                ambient: mean(&|p| p.lighting.ambient),
                tint: [1.0, 1.0, 1.0],
            },
            table_colour: mean3(&|p| p.table_colour),
            background: mean3(&|p| p.background),
            table_friction: mean(&|p| p.table_friction),
            object_friction_scale: 1.0,
            object_mass_scale: 1.0,
            latency_steps: 0,
            gain_scale: 1.0,
            joint_noise_std: 0.0,
            image_noise_std: 0.0,
        }
    }

    /// A built-in profile by name (`lab-a`, `lab-b`, `lab-c`, `neutral`) or `random:<seed>`.
    pub fn named(name: &str) -> Result<LabProfile, RobotError> {
        match name {
            NEUTRAL => Ok(Self::neutral()),
            "lab-a" => Ok(Self::lab_a()),
            "lab-b" => Ok(Self::lab_b()),
            "lab-c" => Ok(Self::lab_c()),
            other => match other.strip_prefix("random:").map(str::parse::<u64>) {
                Some(Ok(seed)) => Ok(Self::random(seed)),
                _ => Err(RobotError::UnknownProfile(other.to_owned())),
            },
        }
    }

    /// A profile from its JSON form (as written by `serde_json`), strictly: unknown fields
    /// and out-of-range parameters are errors.
    pub fn from_json(text: &str) -> Result<LabProfile, RobotError> {
        let p: LabProfile = serde_json::from_str(text)
            .map_err(|e| RobotError::InvalidProfile(format!("JSON: {e}")))?;
        p.validate()?;
        Ok(p)
    }

    /// A random but plausible lab, deterministic in `seed`: every parameter drawn uniformly
    /// from a range that spans (and slightly exceeds) the built-in labs.
    pub fn random(seed: u64) -> LabProfile {
        let mut key = [0u8; 32];
        key[..8].copy_from_slice(&seed.to_le_bytes());
        key[8..27].copy_from_slice(b"rb2-lab-profile-rng");
        let mut rng = ChaCha8Rng::from_seed(key);
        let mut u = |lo: f64, hi: f64| lo + (hi - lo) * unit(&mut rng);
        // Camera on a ring around the workspace centre, looking at it.
        let azimuth = u(-1.2, 1.2);
        let dist = u(0.65, 0.95);
        let height = u(0.5, 1.15);
        let centre = [0.55, 0.0, 0.05];
        let eye = [
            centre[0] + dist * azimuth.cos(),
            centre[1] + dist * azimuth.sin(),
            height,
        ];
        let camera = CameraSpec {
            eye,
            target: [centre[0] + u(-0.05, 0.05), u(-0.05, 0.05), u(0.02, 0.12)],
            up: [0.0, 0.0, 1.0],
            fov_y_deg: u(40.0, 60.0),
        };
        let lighting = Lighting {
            direction: [u(-0.6, 0.6), u(-0.6, 0.6), -1.0],
            intensity: u(0.5, 0.95),
            ambient: u(0.12, 0.35),
            tint: [u(0.8, 1.15), u(0.9, 1.05), u(0.8, 1.15)],
        };
        let table_colour = [u(0.15, 0.7), u(0.15, 0.6), u(0.15, 0.55)];
        let background = [u(0.2, 0.9), u(0.2, 0.9), u(0.2, 0.9)];
        LabProfile {
            name: format!("random:{seed}"),
            camera,
            lighting,
            table_colour,
            background,
            table_friction: u(0.3, 0.9),
            object_friction_scale: u(0.65, 1.3),
            object_mass_scale: u(0.8, 1.2),
            latency_steps: (u(0.0, 3.0).floor() as u32).min(2),
            gain_scale: u(0.8, 1.2),
            joint_noise_std: u(0.0, 1e-3),
            image_noise_std: u(0.0, 0.03),
        }
    }

    /// Checks every parameter is finite and in its physical range, so a hand-edited or
    /// deserialised profile cannot blow up the simulator.
    pub fn validate(&self) -> Result<(), RobotError> {
        let bad = |what: &str| Err(RobotError::InvalidProfile(format!("{}: {what}", self.name)));
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let c = &self.camera;
        if !finite(&c.eye) || !finite(&c.target) || !finite(&c.up) {
            return bad("camera pose not finite");
        }
        let dir: [f64; 3] = std::array::from_fn(|i| c.target[i] - c.eye[i]);
        let norm = dir.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm < 1e-3 {
            return bad("camera eye and target coincide");
        }
        let cross = [
            dir[1] * c.up[2] - dir[2] * c.up[1],
            dir[2] * c.up[0] - dir[0] * c.up[2],
            dir[0] * c.up[1] - dir[1] * c.up[0],
        ];
        if cross.iter().map(|x| x * x).sum::<f64>().sqrt() < 1e-6 * norm {
            return bad("camera up is parallel to the optical axis");
        }
        if !(c.fov_y_deg > 5.0 && c.fov_y_deg < 150.0) {
            return bad("field of view outside (5, 150) degrees");
        }
        let l = &self.lighting;
        if !finite(&l.direction) || l.direction.iter().all(|&x| x == 0.0) {
            return bad("light direction is zero or not finite");
        }
        let in_range = |v: f64, lo: f64, hi: f64| v.is_finite() && v >= lo && v <= hi;
        if !in_range(l.intensity, 0.0, 4.0) || !in_range(l.ambient, 0.0, 4.0) {
            return bad("light intensity outside [0, 4]");
        }
        let colours = l
            .tint
            .iter()
            .chain(self.table_colour.iter())
            .chain(self.background.iter());
        if !colours.into_iter().all(|&v| in_range(v, 0.0, 4.0)) {
            return bad("colour or tint outside [0, 4]");
        }
        if !in_range(self.table_friction, 0.0, 2.0) {
            return bad("table friction outside [0, 2]");
        }
        if !in_range(self.object_friction_scale, 0.1, 3.0)
            || !in_range(self.object_mass_scale, 0.1, 3.0)
        {
            return bad("object friction or mass scale outside [0.1, 3]");
        }
        if self.latency_steps > 30 {
            return bad("latency above 30 control steps (1 s)");
        }
        if !in_range(self.gain_scale, 0.2, 3.0) {
            return bad("gain scale outside [0.2, 3]");
        }
        if !in_range(self.joint_noise_std, 0.0, 0.1) || !in_range(self.image_noise_std, 0.0, 0.5) {
            return bad("sensor noise out of range");
        }
        Ok(())
    }

    /// The canonical text rendering the hash is taken over: one `key=value` line per field in
    /// a fixed order, floats in Rust's shortest round-trip form. Stable across platforms.
    pub fn canonical_text(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::from("rb2-lab-profile v1\n");
        let mut line = |k: &str, v: &[f64]| {
            let vals: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
            let _ = writeln!(s, "{k}={}", vals.join(","));
        };
        let c = &self.camera;
        let l = &self.lighting;
        line("camera.eye", &c.eye);
        line("camera.target", &c.target);
        line("camera.up", &c.up);
        line("camera.fov_y_deg", &[c.fov_y_deg]);
        line("lighting.direction", &l.direction);
        line("lighting.intensity", &[l.intensity]);
        line("lighting.ambient", &[l.ambient]);
        line("lighting.tint", &l.tint);
        line("table_colour", &self.table_colour);
        line("background", &self.background);
        line("table_friction", &[self.table_friction]);
        line("object_friction_scale", &[self.object_friction_scale]);
        line("object_mass_scale", &[self.object_mass_scale]);
        line("gain_scale", &[self.gain_scale]);
        line("joint_noise_std", &[self.joint_noise_std]);
        line("image_noise_std", &[self.image_noise_std]);
        let _ = writeln!(s, "latency_steps={}", self.latency_steps);
        let _ = writeln!(s, "name={:?}", self.name);
        s
    }

    /// BLAKE3 of [`Self::canonical_text`]: the identity an `EvalRun` cites.
    pub fn hash(&self) -> [u8; 32] {
        *blake3::hash(self.canonical_text().as_bytes()).as_bytes()
    }

    /// The hash as lowercase hex.
    pub fn hash_hex(&self) -> String {
        blake3::Hash::from(self.hash()).to_hex().to_string()
    }
}

impl Default for LabProfile {
    fn default() -> Self {
        Self::lab_a()
    }
}

/// Uniform in [0, 1) from 53 random bits.
pub(crate) fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn built_in_profiles_are_valid_and_differ_noticeably() {
        let all: Vec<LabProfile> = PROFILE_NAMES
            .iter()
            .map(|n| LabProfile::named(n).unwrap())
            .collect();
        for p in &all {
            p.validate().unwrap();
        }
        for i in 0..all.len() {
            for j in i + 1..all.len() {
                let (a, b) = (&all[i], &all[j]);
                assert_ne!(a.hash(), b.hash());
                assert_ne!(a.latency_steps, b.latency_steps);
                assert!((a.table_friction - b.table_friction).abs() >= 0.2);
                assert!((a.gain_scale - b.gain_scale).abs() >= 0.1);
                assert_ne!(a.camera.eye, b.camera.eye);
            }
        }
    }

    #[test]
    fn the_neutral_profile_is_the_labs_mean_with_identity_errors() {
        let n = LabProfile::named(NEUTRAL).unwrap();
        n.validate().unwrap();
        assert_eq!(n, LabProfile::neutral());
        let labs: Vec<LabProfile> = PROFILE_NAMES
            .iter()
            .map(|p| LabProfile::named(p).unwrap())
            .collect();
        for l in &labs {
            assert_ne!(l.hash(), n.hash());
        }
        let mean = |f: fn(&LabProfile) -> f64| labs.iter().map(f).sum::<f64>() / 3.0;
        assert!((n.table_friction - mean(|p| p.table_friction)).abs() < 1e-12);
        assert!((n.camera.eye[2] - mean(|p| p.camera.eye[2])).abs() < 1e-12);
        assert!((n.lighting.intensity - mean(|p| p.lighting.intensity)).abs() < 1e-12);
        // Inside the labs' range wherever the labs differ.
        let lo = labs
            .iter()
            .map(|p| p.table_friction)
            .fold(f64::MAX, f64::min);
        let hi = labs
            .iter()
            .map(|p| p.table_friction)
            .fold(f64::MIN, f64::max);
        assert!(n.table_friction > lo && n.table_friction < hi);
        assert_eq!(n.latency_steps, 0);
        assert_eq!(n.gain_scale, 1.0);
        assert_eq!(n.object_mass_scale, 1.0);
        assert_eq!(n.object_friction_scale, 1.0);
        assert_eq!(n.lighting.tint, [1.0; 3]);
        assert_eq!((n.joint_noise_std, n.image_noise_std), (0.0, 0.0));
    }

    #[test]
    fn random_profiles_are_valid_deterministic_and_seed_dependent() {
        for seed in 0..200 {
            let p = LabProfile::random(seed);
            p.validate().unwrap();
            assert_eq!(p, LabProfile::random(seed));
        }
        assert_ne!(LabProfile::random(1).hash(), LabProfile::random(2).hash());
        assert_eq!(
            LabProfile::named("random:7").unwrap(),
            LabProfile::random(7)
        );
    }

    #[test]
    fn hash_is_stable_and_covers_every_field() {
        let a = LabProfile::lab_a();
        assert_eq!(a.hash(), LabProfile::lab_a().hash());
        assert_eq!(a.hash_hex().len(), 64);
        let mut b = a.clone();
        b.image_noise_std += 1e-12;
        assert_ne!(a.hash(), b.hash());
        let mut c = a.clone();
        c.latency_steps = 5;
        assert_ne!(a.hash(), c.hash());
        let mut d = a.clone();
        d.camera.up[0] = 0.1;
        assert_ne!(a.hash(), d.hash());
    }

    #[test]
    fn serde_round_trip_preserves_the_hash() {
        let p = LabProfile::lab_b();
        let json = serde_json::to_string(&p).unwrap();
        let back = LabProfile::from_json(&json).unwrap();
        assert_eq!(back.hash(), p.hash());
        let extra = json.replacen('{', "{\"colour_of_walls\":1,", 1);
        assert!(LabProfile::from_json(&extra).is_err());
        let bad = json.replace("\"gain_scale\":0.85", "\"gain_scale\":-1.0");
        assert_ne!(bad, json);
        assert!(matches!(
            LabProfile::from_json(&bad),
            Err(RobotError::InvalidProfile(_))
        ));
        assert!(LabProfile::from_json("not json").is_err());
    }

    #[test]
    fn bad_profiles_are_rejected_with_a_reason() {
        assert!(matches!(
            LabProfile::named("lab-z"),
            Err(RobotError::UnknownProfile(_))
        ));
        assert!(LabProfile::named("random:x").is_err());
        let mut p = LabProfile::lab_a();
        p.camera.target = p.camera.eye;
        assert!(matches!(p.validate(), Err(RobotError::InvalidProfile(_))));
        let mut p = LabProfile::lab_a();
        p.table_friction = f64::NAN;
        assert!(p.validate().is_err());
        let mut p = LabProfile::lab_a();
        p.camera.up = [0.0, 0.0, 1.0];
        p.camera.eye = [0.55, 0.0, 1.0];
        p.camera.target = [0.55, 0.0, 0.0];
        assert!(p.validate().is_err());
    }
}
