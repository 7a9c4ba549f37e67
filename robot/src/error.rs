//! The one error type of the robot layer.
//!
//! Every fallible entry point (kinematics, scene building, stepping, rendering, profile
//! parsing) returns [`RobotError`], so bad input — a NaN target, an unreachable pose, a
//! zero-sized image, an unknown profile name — becomes a typed error that names what was
//! wrong instead of a panic deep inside the physics engine.

/// What went wrong in the robot layer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotError {
    /// A joint vector held a NaN or an infinity.
    #[error("{what}: joint {joint} is not finite ({value})")]
    NonFinite {
        what: &'static str,
        joint: usize,
        value: f64,
    },
    /// A joint position outside the Franka's mechanical range.
    #[error("joint {joint} position {value:.4} rad is outside [{min:.4}, {max:.4}]")]
    JointLimit {
        joint: usize,
        value: f64,
        min: f64,
        max: f64,
    },
    /// Damped-least-squares IK did not reach the target within tolerance.
    #[error(
        "inverse kinematics did not converge: position error {position_error_m:.4} m, \
         orientation error {orientation_error_rad:.4} rad after {iterations} iterations"
    )]
    IkDidNotConverge {
        position_error_m: f64,
        orientation_error_rad: f64,
        iterations: u32,
    },
    /// `step` called before `reset`, or after the horizon was reached.
    #[error("episode not running: {0}")]
    EpisodeNotRunning(&'static str),
    /// An image size that cannot be rendered (zero, or too large).
    #[error("invalid image size {width}x{height}: {reason}")]
    InvalidImageSize {
        width: u32,
        height: u32,
        reason: &'static str,
    },
    /// A lab profile name that is not one of the built-in ones.
    #[error("unknown lab profile {0:?}: expected lab-a, lab-b, lab-c, neutral or random:<seed>")]
    UnknownProfile(String),
    /// A lab profile whose parameters are out of their physical range.
    #[error("invalid lab profile: {0}")]
    InvalidProfile(String),
    /// The task scene could not be built for this instance.
    #[error("cannot build the {task} scene: {reason}")]
    Scene { task: String, reason: String },
    /// The physics state became non-finite (the simulation exploded).
    #[error("simulation diverged: {0}")]
    Diverged(String),
    /// A backend-level failure (real robot: communication, safety stop).
    #[error("robot backend: {0}")]
    Backend(String),
    /// Writing an image failed.
    #[error("image encoding: {0}")]
    Image(String),
}

/// Checks that every entry of a joint vector is finite.
pub(crate) fn check_finite(what: &'static str, q: &[f64; 7]) -> Result<(), RobotError> {
    match q.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        Some((joint, &value)) => Err(RobotError::NonFinite { what, joint, value }),
        None => Ok(()),
    }
}
