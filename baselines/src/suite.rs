//! A lab's whole baseline suite for one task, as RB2 labs train it: expert demos on its own
//! simulated robot, pose pairs for the encoder, noisy demos and random interaction for MOReL,
//! then the pose pre-training and the five baselines on that data.
//!
//! Both steps resume: the data is collected once (a `READY` marker closes it) and each
//! training resumes from its checkpoint, so an interrupted `rb2 campaign plan --train` (or the
//! `cpu_suite` benchmark) picks up where it stopped.

use std::path::{Path, PathBuf};

use rb2_protocol::task::Task;
use rb2_robot::collect;
use rb2_robot::env::EnvConfig;
use rb2_robot::profile::LabProfile;

use crate::config::TrainConfig;
use crate::error::BaselineError;
use crate::method::Method;
use crate::train::{Progress, TrainOptions, TrainSummary, train_with};

/// How much data the suite collects.
#[derive(Debug, Clone, PartialEq)]
pub struct SuiteData {
    /// Expert demos (the task's whole training grid when None).
    pub demos: Option<usize>,
    /// (image, pose) pairs for the encoder's pre-training (RB2: 1,200).
    pub pose_pairs: u32,
    /// Noise levels of the noisy demos (each over half the demos) for MOReL.
    pub noise: Vec<f64>,
    /// Random-interaction episodes for MOReL.
    pub random_episodes: usize,
}

impl Default for SuiteData {
    fn default() -> SuiteData {
        SuiteData {
            demos: None,
            pose_pairs: 1200,
            noise: vec![0.02, 0.05],
            random_episodes: 30,
        }
    }
}

/// The data directory layout the suite writes and trains from.
pub fn data_dir(root: &Path) -> PathBuf {
    root.join("data")
}

/// The checkpoint directory of `method` in a suite under `root`.
pub fn checkpoint_dir(root: &Path, method: Method) -> PathBuf {
    root.join(method.name())
}

/// Collects the suite's data under `root/data` (once: a finished collection is kept).
/// `progress` gets a line per finished part.
pub fn collect_data(
    task: Task,
    profile: &LabProfile,
    root: &Path,
    env: EnvConfig,
    data: &SuiteData,
    progress: &mut dyn FnMut(&str),
) -> Result<(), BaselineError> {
    let dir = data_dir(root);
    let ready = dir.join("READY");
    if ready.exists() {
        return Ok(());
    }
    let failed = |e: rb2_robot::campaign::CampaignError| BaselineError::Collect(Box::new(e));
    rb2_robot::campaign::collect(
        task,
        profile,
        &dir.join("demos"),
        0,
        data.demos,
        env,
        &mut |_, _, _| {},
    )
    .map_err(failed)?;
    progress("expert demos");
    collect::collect_pose_pairs(
        task,
        profile,
        &dir.join(collect::pose::POSE_FILE),
        data.pose_pairs,
        0,
        env,
        &mut |_, _| {},
    )
    .map_err(failed)?;
    progress("pose pairs");
    collect::collect_noisy_demos(
        task,
        profile,
        &dir.join("noisy"),
        0,
        data.demos.map(|d| d.div_ceil(2)),
        &data.noise,
        env,
        &mut |_, _, _| {},
    )
    .map_err(failed)?;
    collect::collect_random_interaction(
        task,
        profile,
        &dir.join("random"),
        0,
        data.random_episodes,
        0.02,
        0.3,
        env,
        &mut |_, _, _| {},
    )
    .map_err(failed)?;
    progress("noisy demos and random interaction");
    std::fs::write(&ready, b"").map_err(crate::error::io(&ready))?;
    Ok(())
}

/// Trains the pose pre-training and the five baselines on `root/data` into `root/<method>`
/// (each resuming from its checkpoint). Returns each method's summary, pose first.
pub fn train(
    task: Task,
    root: &Path,
    config: &TrainConfig,
    options: &TrainOptions,
    progress: &mut dyn FnMut(Method, &Progress),
) -> Result<Vec<(Method, TrainSummary)>, BaselineError> {
    train_only(task, root, config, options, &Method::ALL, progress)
}

/// [`train`] for some of the baselines only: the pose pre-training (which every baseline's
/// encoder starts from), then those of `methods` in the suite's order.
pub fn train_only(
    task: Task,
    root: &Path,
    config: &TrainConfig,
    options: &TrainOptions,
    methods: &[Method],
    progress: &mut dyn FnMut(Method, &Progress),
) -> Result<Vec<(Method, TrainSummary)>, BaselineError> {
    let pose = checkpoint_dir(root, Method::Pose);
    let mut out = Vec::new();
    for method in Method::ALL
        .into_iter()
        .filter(|m| *m == Method::Pose || methods.contains(m))
    {
        let o = TrainOptions {
            encoder_from: (method != Method::Pose).then(|| pose.clone()),
            ..options.clone()
        };
        let s = train_with(
            method,
            task,
            &data_dir(root),
            &checkpoint_dir(root, method),
            config.clone(),
            &o,
            &mut |p| progress(method, p),
        )?;
        out.push((method, s));
    }
    Ok(out)
}
