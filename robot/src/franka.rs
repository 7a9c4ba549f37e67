//! The Franka Emika Panda as numbers: kinematics, limits, link inertials, FK, Jacobian, IK.
//!
//! Everything the simulator and the scripted experts need to know about the arm lives here
//! as constants in code, so the simulated arm, the experts and a future real-robot backend
//! all agree on one model and nothing depends on a URDF file at run time.
//!
//! * Kinematics: modified Denavit-Hartenberg parameters (Craig convention) as published by
//!   Franka Emika (`^{i-1}T_i = RotX(α_{i-1}) · TransX(a_{i-1}) · RotZ(θ_i) · TransZ(d_i)`),
//!   with the flange 0.107 m beyond joint 7 and the Franka Hand rotated −45° about the flange
//!   z axis, its tool centre point (TCP, between the finger tips) 0.1034 m further.
//! * Limits: the joint position, velocity and torque limits of the Franka datasheet.
//! * Inertials: link masses, centres of mass and inertia tensors (about the COM, in the DH
//!   link frame) from the dynamic identification of Gaz et al., "Dynamic Identification of the
//!   Franka Emika Panda Robot With Retrieval of Feasible Parameters Using Penalty-Based
//!   Optimization", IEEE RA-L 2019, as shipped in `franka_ros`; hand from Franka's datasheet.
//! * IK: damped least squares on the 6-D TCP error with a null-space pull towards the seed
//!   configuration and hard clamping to the joint limits at every iteration.

use nalgebra::{
    Isometry3, Matrix3, Matrix6, SMatrix, Translation3, UnitQuaternion, Vector3, Vector6,
};

use crate::error::{RobotError, check_finite};

/// Number of arm joints.
pub const DOF: usize = 7;

/// One row of the modified DH table: `a_{i-1}`, `d_i`, `α_{i-1}` (the joint angle adds to θ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhRow {
    pub a: f64,
    pub d: f64,
    pub alpha: f64,
}

const FRAC_PI_2: f64 = std::f64::consts::FRAC_PI_2;

/// Modified DH parameters of joints 1..7 (Franka Emika, Craig convention).
pub const DH: [DhRow; DOF] = [
    DhRow {
        a: 0.0,
        d: 0.333,
        alpha: 0.0,
    },
    DhRow {
        a: 0.0,
        d: 0.0,
        alpha: -FRAC_PI_2,
    },
    DhRow {
        a: 0.0,
        d: 0.316,
        alpha: FRAC_PI_2,
    },
    DhRow {
        a: 0.0825,
        d: 0.0,
        alpha: FRAC_PI_2,
    },
    DhRow {
        a: -0.0825,
        d: 0.384,
        alpha: -FRAC_PI_2,
    },
    DhRow {
        a: 0.0,
        d: 0.0,
        alpha: FRAC_PI_2,
    },
    DhRow {
        a: 0.088,
        d: 0.0,
        alpha: FRAC_PI_2,
    },
];

/// Distance from joint 7's frame to the flange along its z axis.
pub const FLANGE_D: f64 = 0.107;
/// Rotation of the Franka Hand about the flange z axis.
pub const HAND_YAW: f64 = -std::f64::consts::FRAC_PI_4;
/// Distance from the flange to the tool centre point (between the finger tips).
pub const TCP_D: f64 = 0.1034;

/// Lower joint position limits (rad).
pub const Q_MIN: [f64; DOF] = [
    -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
];
/// Upper joint position limits (rad).
pub const Q_MAX: [f64; DOF] = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973];
/// Joint velocity limits (rad/s).
pub const DQ_MAX: [f64; DOF] = [2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100];
/// Franka Research 3 joint position limits (rad), from Franka's "Limits for Franka Research
/// 3" (control_parameters, the FR3 datasheet): the same kinematics as the Panda above, but
/// a narrower range on most joints and joint 6's range moved up (0.5445–4.5169). A backend
/// driving an FR3 checks these, not the Panda's.
pub const FR3_Q_MIN: [f64; DOF] = [-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159];
/// Franka Research 3 upper joint position limits (rad).
pub const FR3_Q_MAX: [f64; DOF] = [2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159];
/// Franka Research 3 joint velocity limits (rad/s).
pub const FR3_DQ_MAX: [f64; DOF] = [2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26];
/// Joint torque limits (N·m).
pub const TAU_MAX: [f64; DOF] = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];

/// The RB2 home pose: Franka's "ready" configuration, TCP pointing down about 0.31 m in front
/// of the base and 0.49 m above it, outside every task's workspace (DESIGN §8: the robot
/// starts outside the workspace).
pub const HOME: [f64; DOF] = [
    0.0,
    -std::f64::consts::FRAC_PI_4,
    0.0,
    -3.0 * std::f64::consts::FRAC_PI_4,
    0.0,
    FRAC_PI_2,
    std::f64::consts::FRAC_PI_4,
];

/// A lower "pre-task" home, TCP pointing down 0.447 m in front of the base and 0.326 m above
/// the table, just short of the task workspaces (x ≥ 0.45 m); experts may start here.
pub const HOME_LOW: [f64; DOF] = [0.0, -0.3, 0.0, -2.4, 0.0, 2.1, std::f64::consts::FRAC_PI_4];

/// Mass, centre of mass and inertia tensor (about the COM) of one rigid link, in its frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    pub mass: f64,
    pub com: [f64; 3],
    /// `[ixx, iyy, izz, ixy, ixz, iyz]` in kg·m².
    pub inertia: [f64; 6],
}

impl Inertial {
    /// The symmetric 3×3 inertia tensor.
    pub fn tensor(&self) -> Matrix3<f64> {
        let [xx, yy, zz, xy, xz, yz] = self.inertia;
        Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
    }
}

/// Inertials of links 1..7 in their DH frames (Gaz et al. 2019).
pub const LINKS: [Inertial; DOF] = [
    Inertial {
        mass: 4.970684,
        com: [3.875e-03, 2.081e-03, -4.762e-02],
        inertia: [
            7.0337e-01,
            7.0661e-01,
            9.1170e-03,
            -1.3900e-04,
            6.7720e-03,
            1.9169e-02,
        ],
    },
    Inertial {
        mass: 0.646926,
        com: [-3.141e-03, -2.872e-02, 3.495e-03],
        inertia: [
            7.9620e-03,
            2.8110e-02,
            2.5995e-02,
            -3.9250e-03,
            1.0254e-02,
            7.0400e-04,
        ],
    },
    Inertial {
        mass: 3.228604,
        com: [2.7518e-02, 3.9252e-02, -6.6502e-02],
        inertia: [
            3.7242e-02,
            3.6155e-02,
            1.0830e-02,
            -4.7610e-03,
            -1.1396e-02,
            -1.2805e-02,
        ],
    },
    Inertial {
        mass: 3.587895,
        com: [-5.317e-02, 1.04419e-01, 2.7454e-02],
        inertia: [
            2.5853e-02,
            1.9552e-02,
            2.8323e-02,
            7.7960e-03,
            -1.3320e-03,
            8.6410e-03,
        ],
    },
    Inertial {
        mass: 1.225946,
        com: [-1.1953e-02, 4.1065e-02, -3.8437e-02],
        inertia: [
            3.5549e-02,
            2.9474e-02,
            8.6270e-03,
            -2.1170e-03,
            -4.0370e-03,
            2.2900e-04,
        ],
    },
    Inertial {
        mass: 1.666555,
        com: [6.0149e-02, -1.4117e-02, -1.0517e-02],
        inertia: [
            1.9640e-03,
            4.3540e-03,
            5.4330e-03,
            1.0900e-04,
            -1.1580e-03,
            3.4100e-04,
        ],
    },
    Inertial {
        mass: 7.35522e-01,
        com: [1.0517e-02, -4.252e-03, 6.1597e-02],
        inertia: [
            1.2516e-02,
            1.0027e-02,
            4.8150e-03,
            -4.2800e-04,
            -1.1960e-03,
            -7.4100e-04,
        ],
    },
];

/// The Franka Hand (with fingers), in the hand frame (z along the approach direction).
pub const HAND: Inertial = Inertial {
    mass: 0.73,
    com: [-0.01, 0.0, 0.03],
    inertia: [0.001, 0.0025, 0.0017, 0.0, 0.0, 0.0],
};

/// Reflected rotor inertia per joint (kg·m²), as in MuJoCo Menagerie's Panda model: the
/// motors' inertia seen through the gears, which dominates the distal joints' dynamics.
pub const ARMATURE: [f64; DOF] = [0.1; DOF];

/// Transform of frame `i` (1-based, joint `i`) relative to frame `i-1` at joint angle `theta`.
pub fn dh_transform(row: &DhRow, theta: f64) -> Isometry3<f64> {
    let rx = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), row.alpha);
    let rz = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta);
    let tx = Vector3::new(row.a, 0.0, 0.0);
    let tz = Vector3::new(0.0, 0.0, row.d);
    // RotX(α) · TransX(a) · RotZ(θ) · TransZ(d)
    let rotation = rx * rz;
    let translation = rx * tx + rotation * tz;
    Isometry3::from_parts(Translation3::from(translation), rotation)
}

/// The fixed transform from joint 7's frame to the flange.
pub fn flange_offset() -> Isometry3<f64> {
    Isometry3::translation(0.0, 0.0, FLANGE_D)
}

/// The fixed transform from the flange to the hand frame (−45° about z).
pub fn hand_offset() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), HAND_YAW),
    )
}

/// The fixed transform from the flange to the TCP.
pub fn tcp_offset() -> Isometry3<f64> {
    hand_offset() * Isometry3::translation(0.0, 0.0, TCP_D)
}

/// Poses of the link frames 1..7 in the base frame.
pub fn link_frames(q: &[f64; DOF]) -> [Isometry3<f64>; DOF] {
    let mut out = [Isometry3::identity(); DOF];
    let mut t = Isometry3::identity();
    for i in 0..DOF {
        t *= dh_transform(&DH[i], q[i]);
        out[i] = t;
    }
    out
}

/// Pose of the flange in the base frame.
pub fn fk_flange(q: &[f64; DOF]) -> Isometry3<f64> {
    link_frames(q)[DOF - 1] * flange_offset()
}

/// Pose of the tool centre point in the base frame.
pub fn fk_tcp(q: &[f64; DOF]) -> Isometry3<f64> {
    fk_flange(q) * tcp_offset()
}

/// Geometric Jacobian of a point rigidly attached to the flange (`offset` from the flange),
/// base frame: rows 0..3 linear velocity, rows 3..6 angular velocity.
pub fn jacobian(q: &[f64; DOF], offset: &Isometry3<f64>) -> SMatrix<f64, 6, DOF> {
    let frames = link_frames(q);
    let p = (frames[DOF - 1] * flange_offset() * offset)
        .translation
        .vector;
    let mut j = SMatrix::<f64, 6, DOF>::zeros();
    for (i, f) in frames.iter().enumerate() {
        let z = f.rotation * Vector3::z();
        let o = f.translation.vector;
        let lin = z.cross(&(p - o));
        j.fixed_view_mut::<3, 1>(0, i).copy_from(&lin);
        j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
    }
    j
}

/// Joint torques that hold the arm (and the hand) still against gravity `g` (base frame),
/// from the published inertials: `τ = −Σ_i J_{c,i}ᵀ m_i g`.
pub fn gravity_torques(q: &[f64; DOF], g: Vector3<f64>) -> [f64; DOF] {
    let frames = link_frames(q);
    let hand = frames[DOF - 1] * flange_offset() * hand_offset();
    let bodies = LINKS
        .iter()
        .enumerate()
        .map(|(i, l)| (i, frames[i], l))
        .chain(std::iter::once((DOF - 1, hand, &HAND)));
    let mut tau = [0.0; DOF];
    for (last_joint, pose, inertial) in bodies {
        let c = pose * nalgebra::Point3::from(Vector3::from(inertial.com));
        let f = g * inertial.mass;
        for (j, frame) in frames.iter().enumerate().take(last_joint + 1) {
            let z = frame.rotation * Vector3::z();
            let r = c.coords - frame.translation.vector;
            tau[j] -= z.dot(&r.cross(&f));
        }
    }
    tau
}

/// Checks every joint against the position limits.
pub fn check_limits(q: &[f64; DOF]) -> Result<(), RobotError> {
    check_finite("joint positions", q)?;
    for (joint, &value) in q.iter().enumerate() {
        if value < Q_MIN[joint] || value > Q_MAX[joint] {
            return Err(RobotError::JointLimit {
                joint,
                value,
                min: Q_MIN[joint],
                max: Q_MAX[joint],
            });
        }
    }
    Ok(())
}

/// Clamps every joint into its position range (NaN maps to the range centre).
pub fn clamp_to_limits(q: &[f64; DOF]) -> [f64; DOF] {
    std::array::from_fn(|i| {
        if q[i].is_nan() {
            0.5 * (Q_MIN[i] + Q_MAX[i])
        } else {
            q[i].clamp(Q_MIN[i], Q_MAX[i])
        }
    })
}

/// Options of the damped-least-squares IK.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkOptions {
    /// Damping λ of `Jᵀ(JJᵀ + λ²I)⁻¹`.
    pub damping: f64,
    pub max_iterations: u32,
    /// Converged when the TCP is within this distance of the target (m)...
    pub position_tolerance: f64,
    /// ...and within this rotation angle (rad).
    pub orientation_tolerance: f64,
    /// Weight of the orientation error relative to the position error (m per rad).
    pub orientation_weight: f64,
    /// Gain of the null-space pull towards the seed configuration.
    pub null_space_gain: f64,
    /// Largest joint step per iteration (rad), for robustness far from the target.
    pub max_step: f64,
    /// Margin kept from the joint limits (rad).
    pub limit_margin: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            damping: 0.02,
            max_iterations: 300,
            position_tolerance: 1e-4,
            orientation_tolerance: 1e-3,
            orientation_weight: 0.3,
            null_space_gain: 0.05,
            max_step: 0.2,
            limit_margin: 1e-3,
        }
    }
}

/// 6-D error from `current` to `target`: position difference and rotation vector.
fn pose_error(current: &Isometry3<f64>, target: &Isometry3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let dp = target.translation.vector - current.translation.vector;
    let dr = (target.rotation * current.rotation.inverse()).scaled_axis();
    (dp, dr)
}

/// Damped-least-squares inverse kinematics for the TCP pose `target` (base frame), starting at
/// `seed`. Returns a configuration inside the joint limits whose TCP is within tolerance.
pub fn ik(
    target: &Isometry3<f64>,
    seed: &[f64; DOF],
    opts: &IkOptions,
) -> Result<[f64; DOF], RobotError> {
    ik_with_offset(target, &tcp_offset(), seed, opts)
}

/// [`ik`] for an arbitrary tool frame `offset` from the flange.
pub fn ik_with_offset(
    target: &Isometry3<f64>,
    offset: &Isometry3<f64>,
    seed: &[f64; DOF],
    opts: &IkOptions,
) -> Result<[f64; DOF], RobotError> {
    check_finite("IK seed", seed)?;
    let t = target.translation.vector;
    let r = target.rotation.coords;
    if !(t.iter().all(|v| v.is_finite()) && r.iter().all(|v| v.is_finite())) {
        return Err(RobotError::NonFinite {
            what: "IK target",
            joint: 0,
            value: f64::NAN,
        });
    }
    let lo: [f64; DOF] = std::array::from_fn(|i| Q_MIN[i] + opts.limit_margin);
    let hi: [f64; DOF] = std::array::from_fn(|i| Q_MAX[i] - opts.limit_margin);
    let rest = *seed;
    let mut q: [f64; DOF] = std::array::from_fn(|i| seed[i].clamp(lo[i], hi[i]));
    let w = opts.orientation_weight;
    let mut last = (f64::INFINITY, f64::INFINITY);
    for _ in 0..opts.max_iterations {
        let current = fk_flange(&q) * offset;
        let (dp, dr) = pose_error(&current, target);
        last = (dp.norm(), dr.norm());
        if last.0 <= opts.position_tolerance && last.1 <= opts.orientation_tolerance {
            return Ok(q);
        }
        let mut j = jacobian(&q, offset);
        for c in 0..DOF {
            for row in 3..6 {
                j[(row, c)] *= w;
            }
        }
        let e = Vector6::new(dp.x, dp.y, dp.z, w * dr.x, w * dr.y, w * dr.z);
        // Damping fades out near the target so the last millimetres converge quickly; the
        // step cap below keeps the undamped steps bounded near singularities.
        let err = (dp.norm() + w * dr.norm()).min(0.05) / 0.05;
        let lambda2 = opts.damping.powi(2) * err.max(1e-4);
        let jjt = j * j.transpose() + Matrix6::identity() * lambda2;
        let Some(inv) = jjt.try_inverse() else {
            break;
        };
        let pinv = j.transpose() * inv;
        let dq_task = pinv * e;
        // Null-space pull towards the seed keeps the solution near the expert's posture.
        let null = SMatrix::<f64, DOF, DOF>::identity() - pinv * j;
        let pull = SMatrix::<f64, DOF, 1>::from_fn(|i, _| rest[i] - q[i]);
        // Null-space pull only while far away: the damped pseudo-inverse leaks it into the
        // task space, which would stall the final convergence.
        let ns_gain = if err >= 0.2 {
            opts.null_space_gain
        } else {
            0.0
        };
        let dq = dq_task + null * pull * ns_gain;
        let norm = dq.amax();
        let scale = if norm > opts.max_step {
            opts.max_step / norm
        } else {
            1.0
        };
        for i in 0..DOF {
            q[i] = (q[i] + dq[i] * scale).clamp(lo[i], hi[i]);
        }
    }
    Err(RobotError::IkDidNotConverge {
        position_error_m: last.0,
        orientation_error_rad: last.1,
        iterations: opts.max_iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_chacha::ChaCha8Rng;
    use rand_core::{RngCore, SeedableRng};

    fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (rng.next_u64() as f64 / u64::MAX as f64)
    }

    fn random_q(rng: &mut ChaCha8Rng, margin: f64) -> [f64; DOF] {
        std::array::from_fn(|i| uniform(rng, Q_MIN[i] + margin, Q_MAX[i] - margin))
    }

    #[test]
    fn flange_at_zero_configuration_matches_the_published_geometry() {
        let f = fk_flange(&[0.0; DOF]);
        let p = f.translation.vector;
        assert!((p - Vector3::new(0.088, 0.0, 0.926)).norm() < 1e-9, "{p}");
        // The flange z axis points straight down at q = 0.
        let z = f.rotation * Vector3::z();
        assert!((z - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9, "{z}");
        let tcp = fk_tcp(&[0.0; DOF]).translation.vector;
        assert!((tcp - Vector3::new(0.088, 0.0, 0.926 - TCP_D)).norm() < 1e-9);
    }

    #[test]
    fn home_pose_tcp_is_the_franka_ready_pose_and_outside_the_workspaces() {
        let tcp = fk_tcp(&HOME);
        let p = tcp.translation.vector;
        // Franka's documented O_T_EE at the ready pose: (0.307, 0, 0.487), z down.
        assert!((p - Vector3::new(0.3069, 0.0, 0.4866)).norm() < 2e-3, "{p}");
        let z = tcp.rotation * Vector3::z();
        assert!(z.z < -0.999, "{z}");
        check_limits(&HOME).unwrap();
        check_limits(&HOME_LOW).unwrap();
        for q in [HOME, HOME_LOW] {
            assert!(fk_tcp(&q).translation.x < 0.45);
        }
    }

    #[test]
    fn limits_are_enforced() {
        let mut q = HOME;
        q[3] = 0.0; // joint 4 must stay below -0.0698
        assert!(matches!(
            check_limits(&q),
            Err(RobotError::JointLimit { joint: 3, .. })
        ));
        q = HOME;
        q[1] = f64::NAN;
        assert!(matches!(
            check_limits(&q),
            Err(RobotError::NonFinite { joint: 1, .. })
        ));
        let c = clamp_to_limits(&[10.0, -10.0, f64::NAN, 0.0, 0.0, -1.0, 0.0]);
        check_limits(&c).unwrap();
        assert_eq!(c[0], Q_MAX[0]);
        assert_eq!(c[1], Q_MIN[1]);
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..20 {
            let q = random_q(&mut rng, 0.1);
            let j = jacobian(&q, &tcp_offset());
            let h = 1e-6;
            for i in 0..DOF {
                let mut qp = q;
                qp[i] += h;
                let (dp, dr) = pose_error(&fk_tcp(&q), &fk_tcp(&qp));
                for r in 0..3 {
                    assert!((j[(r, i)] - dp[r] / h).abs() < 1e-5);
                    assert!((j[(r + 3, i)] - dr[r] / h).abs() < 1e-5);
                }
            }
        }
    }

    #[test]
    fn ik_round_trips_random_reachable_poses() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let opts = IkOptions::default();
        let mut solved = 0;
        let n = 60;
        for _ in 0..n {
            let q_true = random_q(&mut rng, 0.2);
            let target = fk_tcp(&q_true);
            // Seed near the truth, as an expert tracking a trajectory would.
            let seed: [f64; DOF] =
                std::array::from_fn(|i| q_true[i] + uniform(&mut rng, -0.3, 0.3));
            if let Ok(q) = ik(&target, &seed, &opts) {
                check_limits(&q).unwrap();
                let (dp, dr) = pose_error(&fk_tcp(&q), &target);
                assert!(dp.norm() <= opts.position_tolerance + 1e-12);
                assert!(dr.norm() <= opts.orientation_tolerance + 1e-12);
                solved += 1;
            }
        }
        assert!(solved >= n * 9 / 10, "solved {solved} of {n}");
    }

    #[test]
    fn ik_from_home_reaches_table_top_poses_pointing_down() {
        let opts = IkOptions::default();
        let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        for &(x, y, z) in &[
            (0.45, -0.15, 0.10),
            (0.65, 0.15, 0.10),
            (0.55, 0.0, 0.25),
            (0.50, 0.12, 0.05),
        ] {
            let target = Isometry3::from_parts(Translation3::new(x, y, z), down);
            let q = ik(&target, &HOME, &opts).unwrap();
            let p = fk_tcp(&q).translation.vector;
            assert!((p - Vector3::new(x, y, z)).norm() < 1e-4);
        }
    }

    #[test]
    fn ik_reports_unreachable_targets_as_errors() {
        let far = Isometry3::translation(2.0, 0.0, 0.5);
        assert!(matches!(
            ik(&far, &HOME, &IkOptions::default()),
            Err(RobotError::IkDidNotConverge { .. })
        ));
        let nan = Isometry3::translation(f64::NAN, 0.0, 0.5);
        assert!(ik(&nan, &HOME, &IkOptions::default()).is_err());
    }

    #[test]
    fn gravity_torques_vanish_when_upright_and_load_the_shoulder_when_stretched() {
        let g = Vector3::new(0.0, 0.0, -9.81);
        // Joint 1 always carries no gravity torque (vertical axis).
        let mut q = HOME;
        assert!(gravity_torques(&q, g)[0].abs() < 1e-9);
        // Stretching the arm forward loads the shoulder (joint 2) much more.
        let home = gravity_torques(&q, g)[1].abs();
        q[3] = -0.3;
        let stretched = gravity_torques(&q, g)[1].abs();
        assert!(stretched > home + 5.0, "{home} -> {stretched}");
        assert!(stretched < TAU_MAX[1]);
    }

    #[test]
    fn inertia_tensors_are_physically_valid() {
        for l in LINKS.iter().chain(std::iter::once(&HAND)) {
            let eig = l.tensor().symmetric_eigenvalues();
            assert!(eig.iter().all(|&e| e > 0.0), "{eig}");
            let (a, b, c) = (eig[0], eig[1], eig[2]);
            assert!(a + b >= c - 1e-9 && a + c >= b - 1e-9 && b + c >= a - 1e-9);
        }
    }
}
