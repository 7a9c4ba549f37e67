//! The data sets the baselines train on besides plain expert demonstrations (issue 12).
//!
//! - [`pose`]: (image, object position) pairs for the vision stack's pose pre-training,
//!   generated from the simulator's privileged state with the object placed anywhere in the
//!   workspace and the hand at a randomised pose.
//! - [`noise`]: the scripted expert replayed with Gaussian action noise at several levels,
//!   and random interaction — MOReL's exploration data.
//! - [`labels`]: the per-episode "first successful step" that MOReL's reward is built from,
//!   kept beside an episode dataset so the episode format itself stays unchanged.
//!
//! Everything here is a library function; `rb2 collect` wires the modes to its flags.

pub mod labels;
pub mod noise;
pub mod pose;

pub use labels::{SuccessLabel, read_success_labels};
pub use noise::{
    NoisyPolicy, RandomPolicy, collect_noisy_demos, collect_random_interaction, gaussian,
};
pub use pose::{PoseDataset, PoseHeader, PosePair, collect_pose_pairs, pose_target_name};
