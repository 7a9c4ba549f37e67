//! What can go wrong driving a real robot, for every backend.

use std::time::Duration;

use rb2_robot::error::RobotError;
use rb2_robot::ros2::msg::CdrError;
use rb2_robot::ros2::rmw::RmwError;

use crate::safety::SafetyError;

#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    #[error("backend settings: {0}")]
    Settings(String),
    #[error("Zenoh: {what}: {why}")]
    Zenoh { what: &'static str, why: String },
    #[error("FCI: {what}: {why}")]
    Fci { what: &'static str, why: String },
    #[error(transparent)]
    Rmw(#[from] RmwError),
    #[error("{0}")]
    Cdr(#[from] CdrError),
    #[error("unsafe target, not sent: {0}")]
    Safety(#[from] SafetyError),
    #[error("no {source_name} reading yet (is the robot's driver running and reachable?)")]
    NoReading { source_name: String },
    #[error(
        "the last {source_name} reading is {age_ms} ms old (limit {limit_ms} ms): link or driver lost"
    )]
    Stale {
        source_name: String,
        age_ms: u128,
        limit_ms: u128,
    },
    #[error("control period missed by {late_ms} ms (a period is {period_ms} ms)")]
    Deadline { late_ms: u128, period_ms: u128 },
    #[error("the move to the start pose did not arrive within {0:?} (joint {1} is {2:.4} rad off)")]
    HomeTimeout(Duration, usize, f64),
    #[error("interrupted (Ctrl-C): holding the measured position")]
    Halted,
    #[error("the backend stopped ({0}); reset to go on")]
    Stopped(String),
    #[error("this backend has no camera configured")]
    NoCamera,
    #[error(
        "a real robot's task metric is the operator's reading, entered at the end of the \
         episode (rb2 campaign run asks for it); the backend cannot measure it"
    )]
    MetricIsTheOperators,
}

impl From<BackendError> for RobotError {
    fn from(e: BackendError) -> RobotError {
        RobotError::Backend(e.to_string())
    }
}
