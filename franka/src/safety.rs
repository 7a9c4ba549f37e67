//! The checks a joint target passes before any backend sends it to a robot.
//!
//! A learned policy can emit anything; the robot's own reflexes (libfranka's limits,
//! franka_ros2's controllers) stop it only after the fact, with a fault the operator must
//! clear. So every target is checked here first: finite, inside the joint range less a
//! margin, no joint further than the speed budget allows in one control period from the last
//! target, and the tool centre point inside a box around the table. A target that fails is
//! never sent; the backend stops (holds its measured position) and reports which rule broke.

use rb2_robot::franka::{self, DOF};

/// Which arm: the joint ranges and rated speeds differ (the kinematics do not).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arm {
    /// Franka Research 3 (FCI v10, franka_ros2).
    Fr3,
    /// Franka Emika Panda / FER (FCI v5).
    Panda,
}

impl Arm {
    /// (lower, upper) joint position limits and rated joint speeds.
    pub fn limits(
        self,
    ) -> (
        &'static [f64; DOF],
        &'static [f64; DOF],
        &'static [f64; DOF],
    ) {
        match self {
            Arm::Fr3 => (&franka::FR3_Q_MIN, &franka::FR3_Q_MAX, &franka::FR3_DQ_MAX),
            Arm::Panda => (&franka::Q_MIN, &franka::Q_MAX, &franka::DQ_MAX),
        }
    }
}

/// The limits a backend enforces on every target.
#[derive(Debug, Clone, PartialEq)]
pub struct Safety {
    /// The arm whose joint ranges and speeds apply.
    pub arm: Arm,
    /// Kept clear of each end of a joint's mechanical range (rad).
    pub joint_margin_rad: f64,
    /// The fraction of each joint's rated speed a target may ask for: one control period's
    /// step is at most `DQ_MAX × fraction / control_hz`.
    pub speed_fraction: f64,
    /// The box the TCP must stay in, in the robot's base frame (m): `[min, max]` per axis.
    pub workspace: [[f64; 2]; 3],
}

impl Default for Safety {
    /// Conservative for a first day on an FR3: 0.05 rad from every end stop, a quarter of
    /// the rated joint speed, and a box of 1.7 m × 1.7 m × 1.2 m around the base, above the
    /// table plane (z ≥ 0.02 m).
    fn default() -> Self {
        Safety {
            arm: Arm::Fr3,
            joint_margin_rad: 0.05,
            speed_fraction: 0.25,
            workspace: [[-0.85, 0.85], [-0.85, 0.85], [0.02, 1.2]],
        }
    }
}

/// Which rule a target broke.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SafetyError {
    #[error("target joint {joint} is not finite ({value})")]
    NonFinite { joint: usize, value: f64 },
    #[error(
        "target joint {joint} = {value:.4} rad is outside [{min:.4}, {max:.4}] (range less the margin)"
    )]
    JointLimit {
        joint: usize,
        value: f64,
        min: f64,
        max: f64,
    },
    #[error(
        "target joint {joint} moves {step:.4} rad in one control period; at most {max:.4} \
         ({fraction} of its rated speed at {hz} Hz)"
    )]
    Step {
        joint: usize,
        step: f64,
        max: f64,
        fraction: f64,
        hz: u32,
    },
    #[error("the target puts the TCP at ({x:.3}, {y:.3}, {z:.3}) m, outside the workspace box")]
    Workspace { x: f64, y: f64, z: f64 },
    #[error("invalid safety settings: {0}")]
    Settings(&'static str),
}

impl Safety {
    /// Refuses settings that would disable a check or can never be met.
    pub fn validate(&self) -> Result<(), SafetyError> {
        if !(self.joint_margin_rad.is_finite() && self.joint_margin_rad >= 0.0) {
            return Err(SafetyError::Settings("joint margin must be ≥ 0"));
        }
        if !(self.speed_fraction > 0.0 && self.speed_fraction <= 1.0) {
            return Err(SafetyError::Settings("speed fraction must be in (0, 1]"));
        }
        if self
            .workspace
            .iter()
            .any(|[lo, hi]| !(lo.is_finite() && hi.is_finite() && lo < hi))
        {
            return Err(SafetyError::Settings("each workspace axis needs min < max"));
        }
        Ok(())
    }

    /// The largest step of `joint` in one period at `hz`.
    pub fn max_step(&self, joint: usize, hz: u32) -> f64 {
        let (_, _, dq_max) = self.arm.limits();
        dq_max.get(joint).copied().unwrap_or(0.0) * self.speed_fraction / f64::from(hz.max(1))
    }

    /// Checks `target`, `from` the previous target (or the measured position), at `hz`.
    pub fn check(
        &self,
        target: &[f64; DOF],
        from: &[f64; DOF],
        hz: u32,
    ) -> Result<(), SafetyError> {
        self.check_pose(target)?;
        for (joint, (t, f)) in target.iter().zip(from).enumerate() {
            let (step, max) = ((t - f).abs(), self.max_step(joint, hz));
            // 1e-9 rad of slack: `toward`'s full step, re-measured in floating point.
            if step.is_nan() || step > max + 1e-9 {
                return Err(SafetyError::Step {
                    joint,
                    step,
                    max,
                    fraction: self.speed_fraction,
                    hz,
                });
            }
        }
        Ok(())
    }

    /// The checks that need no previous target: finite, joint range, workspace box.
    pub fn check_pose(&self, target: &[f64; DOF]) -> Result<(), SafetyError> {
        let (q_min, q_max, _) = self.arm.limits();
        for (joint, &value) in target.iter().enumerate() {
            if !value.is_finite() {
                return Err(SafetyError::NonFinite { joint, value });
            }
            let min = q_min.get(joint).copied().unwrap_or(0.0) + self.joint_margin_rad;
            let max = q_max.get(joint).copied().unwrap_or(0.0) - self.joint_margin_rad;
            if !(min..=max).contains(&value) {
                return Err(SafetyError::JointLimit {
                    joint,
                    value,
                    min,
                    max,
                });
            }
        }
        let p = franka::fk_tcp(target).translation.vector;
        let inside = [p.x, p.y, p.z]
            .iter()
            .zip(&self.workspace)
            .all(|(v, [lo, hi])| (*lo..=*hi).contains(v));
        if !inside {
            return Err(SafetyError::Workspace {
                x: p.x,
                y: p.y,
                z: p.z,
            });
        }
        Ok(())
    }

    /// The joint of `a` farthest from `b`, and how far (rad).
    pub fn farthest_joint(a: &[f64; DOF], b: &[f64; DOF]) -> (usize, f64) {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .enumerate()
            .fold((0, 0.0), |m, (j, d)| if d > m.1 { (j, d) } else { m })
    }

    /// The next point of a slow move from `from` to `goal`: every joint as far toward its
    /// goal as one period's step allows.
    pub fn toward(&self, from: &[f64; DOF], goal: &[f64; DOF], hz: u32) -> [f64; DOF] {
        let mut next = *from;
        for (joint, (n, g)) in next.iter_mut().zip(goal).enumerate() {
            let max = self.max_step(joint, hz);
            *n += (g - *n).clamp(-max, max);
        }
        next
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_arm_is_held_to_its_own_joint_ranges_and_speeds() {
        let fr3 = Safety::default();
        let panda = Safety {
            arm: Arm::Panda,
            ..Safety::default()
        };
        // Joint 6 at 0.3 rad: inside a Panda's range (from -0.0175), below an FR3's (0.5445).
        let mut q = franka::HOME;
        q[5] = 0.3;
        assert!(panda.check_pose(&q).is_ok());
        assert!(matches!(
            fr3.check_pose(&q),
            Err(SafetyError::JointLimit { joint: 5, .. })
        ));
        // Joint 5 may turn faster on an FR3 (5.26 rad/s) than on a Panda (2.61 rad/s).
        assert!((fr3.max_step(4, 30) - 5.26 * 0.25 / 30.0).abs() < 1e-12);
        assert!((panda.max_step(4, 30) - 2.61 * 0.25 / 30.0).abs() < 1e-12);
        assert!(fr3.check_pose(&franka::HOME).is_ok() && panda.check_pose(&franka::HOME).is_ok());
    }

    #[test]
    fn settings_that_would_disable_a_check_are_refused() {
        for bad in [
            Safety {
                speed_fraction: 0.0,
                ..Safety::default()
            },
            Safety {
                speed_fraction: 1.5,
                ..Safety::default()
            },
            Safety {
                joint_margin_rad: f64::NAN,
                ..Safety::default()
            },
            Safety {
                workspace: [[0.5, -0.5], [-1.0, 1.0], [0.0, 1.0]],
                ..Safety::default()
            },
        ] {
            assert!(
                matches!(bad.validate(), Err(SafetyError::Settings(_))),
                "{bad:?}"
            );
        }
    }
}
