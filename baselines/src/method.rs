//! The methods `rb2 train --method` accepts, with their exact command-line names.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::BaselineError;

/// A trainable method: the pose pre-training of the vision stack, or one of the five RB2
/// baselines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Method {
    #[serde(rename = "pose")]
    Pose,
    #[serde(rename = "bc-open")]
    BcOpen,
    #[serde(rename = "ndp")]
    Ndp,
    #[serde(rename = "bc-closed")]
    BcClosed,
    #[serde(rename = "bc-lstm")]
    BcLstm,
    #[serde(rename = "morel")]
    Morel,
}

impl Method {
    pub const ALL: [Method; 6] = [
        Method::Pose,
        Method::BcOpen,
        Method::Ndp,
        Method::BcClosed,
        Method::BcLstm,
        Method::Morel,
    ];

    /// The command-line (and checkpoint) name.
    pub fn name(self) -> &'static str {
        match self {
            Method::Pose => "pose",
            Method::BcOpen => "bc-open",
            Method::Ndp => "ndp",
            Method::BcClosed => "bc-closed",
            Method::BcLstm => "bc-lstm",
            Method::Morel => "morel",
        }
    }

    /// Whether the trained checkpoint is a policy (everything but the pose pre-training).
    pub fn is_policy(self) -> bool {
        self != Method::Pose
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = BaselineError;
    fn from_str(s: &str) -> Result<Method, BaselineError> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| BaselineError::UnknownMethod(s.to_owned()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_are_errors() {
        for m in Method::ALL {
            assert_eq!(m.name().parse::<Method>().unwrap(), m);
            assert_eq!(serde_json::to_string(&m).unwrap(), format!("\"{m}\""));
        }
        assert!(matches!(
            "bc".parse::<Method>(),
            Err(BaselineError::UnknownMethod(_))
        ));
        assert!(!Method::Pose.is_policy());
    }
}
