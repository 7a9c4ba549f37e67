//! `train(method, task, data, out, preset, device, seed, progress)`: the whole training run
//! of one method, resumable.
//!
//! A run is a plan of stages with a global epoch counter: the pose pre-training of the
//! encoder (when the data directory holds pose pairs, or alone for `--method pose`), then
//! the method's own stages (MOReL: BC-Closed, the dynamics ensemble, the reward model). A
//! checkpoint is written every `checkpoint_every` epochs and at the end. Started again on an
//! output directory that holds a checkpoint of the same configuration, code and data, a run
//! continues after the last saved epoch (an interrupted run loses at most
//! `checkpoint_every` epochs; Adam's moment estimates restart at the resume point, the
//! shuffling does not — it depends only on seed and epoch). A finished run is not repeated.
//! A different configuration in the same directory is an error, not an overwrite.

mod batch;
pub mod stages;

use std::path::{Path, PathBuf};
use std::time::Instant;

use rb2_protocol::task::Task;
use tch::Kind;

use crate::checkpoint::{self, CHECKPOINT_FORMAT_VERSION, Checkpoint, CheckpointMeta};
use crate::config::{Preset, TrainConfig};
use crate::data::dataset::{Dataset, Selection};
use crate::data::norm::{Affine, NormStats};
use crate::data::poses::{self, PoseTensors};
use crate::device::DeviceChoice;
use crate::error::BaselineError;
use crate::identity::{self, MethodIdentity};
use crate::method::Method;
use crate::model::{Model, ModelSpec};
use stages::{Data, Stage};

/// One progress report (after each epoch).
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    pub stage: &'static str,
    /// Epochs done over the whole plan, and planned.
    pub epoch: usize,
    pub total_epochs: usize,
    pub loss: f64,
    pub samples_per_s: f64,
}

/// Settings besides the configuration.
#[derive(Debug, Clone, Default)]
pub struct TrainOptions {
    pub device: DeviceChoice,
    pub seed: u64,
    /// Take the encoder from this pose checkpoint instead of pre-training it here.
    pub encoder_from: Option<PathBuf>,
    /// Stop (with a checkpoint) after this many epochs in this call; a later call resumes.
    pub stop_after: Option<usize>,
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct TrainSummary {
    pub checkpoint: PathBuf,
    pub identity: MethodIdentity,
    /// Epochs run by this call (0 if the directory held a finished run).
    pub epochs_run: usize,
    /// The epoch this call resumed after, if it resumed.
    pub resumed_after: Option<usize>,
    /// (stage, first epoch's loss, last epoch's loss) of the stages run by this call.
    pub losses: Vec<(String, f64, f64)>,
    pub samples_per_s: f64,
    pub seconds: f64,
}

/// Trains `method` for `task` on the data under `data_dir` into `out_dir` with a preset.
#[allow(clippy::too_many_arguments)]
pub fn train(
    method: Method,
    task: Task,
    data_dir: &Path,
    out_dir: &Path,
    preset: Preset,
    device: DeviceChoice,
    seed: u64,
    progress: &mut dyn FnMut(&Progress),
) -> Result<TrainSummary, BaselineError> {
    train_with(
        method,
        task,
        data_dir,
        out_dir,
        preset.config(),
        &TrainOptions {
            device,
            seed,
            encoder_from: None,
            stop_after: None,
        },
        progress,
    )
}

/// The stages of a run and their epoch counts.
fn plan(method: Method, cfg: &TrainConfig, pose: bool) -> Vec<(Stage, usize)> {
    let mut p = Vec::new();
    if pose {
        p.push((Stage::Pose, cfg.pose.epochs));
    }
    match method {
        Method::Pose => {}
        Method::BcClosed => p.push((Stage::BcClosed, cfg.bc_closed.epochs)),
        Method::BcOpen => p.push((Stage::BcOpen, cfg.bc_open.epochs)),
        Method::Ndp => p.push((Stage::Ndp, cfg.ndp.epochs)),
        Method::BcLstm => p.push((Stage::BcLstm, cfg.bc_lstm.epochs)),
        Method::Morel => {
            p.push((Stage::BcClosed, cfg.bc_closed.epochs));
            p.push((Stage::MorelDynamics, cfg.morel.dynamics.epochs));
            p.push((Stage::MorelReward, cfg.morel.reward.epochs));
        }
    }
    p
}

/// Copies the encoder of a pose checkpoint into `model`.
fn take_encoder(
    model: &Model,
    from: &Path,
    task: Task,
) -> Result<rb2_protocol::ids::Digest, BaselineError> {
    let ck = Checkpoint::open(from)?;
    ck.expect(Some(task), Some(Method::Pose))?;
    let src = ck.load_model(tch::Device::Cpu)?;
    let theirs: std::collections::BTreeMap<String, tch::Tensor> =
        src.named_tensors().into_iter().collect();
    tch::no_grad(|| -> Result<(), BaselineError> {
        for (name, t) in model.named_tensors() {
            if !name.starts_with("net.encoder.") {
                continue;
            }
            let s = theirs
                .get(&name)
                .ok_or_else(|| BaselineError::CheckpointCorrupt {
                    path: ck.dir.clone(),
                    reason: format!("lacks {name}"),
                })?;
            if s.size() != t.size() {
                return Err(BaselineError::CheckpointShape {
                    path: ck.dir.clone(),
                    name,
                    found: s.size(),
                    expected: t.size(),
                });
            }
            let mut d = t.shallow_clone();
            d.copy_(&s.to_device(t.device()));
        }
        Ok(())
    })?;
    Ok(ck.weights_hash)
}

/// Trains with a full configuration (tests, custom budgets).
pub fn train_with(
    method: Method,
    task: Task,
    data_dir: &Path,
    out_dir: &Path,
    config: TrainConfig,
    options: &TrainOptions,
    progress: &mut dyn FnMut(&Progress),
) -> Result<TrainSummary, BaselineError> {
    config.validate()?;
    let device = options.device.resolve()?;
    if config.threads > 0 {
        tch::set_num_threads(config.threads);
    }
    tch::manual_seed(options.seed as i64);
    let started = Instant::now();

    // Data.
    let pose_file = poses::pose_file(data_dir);
    let want_poses =
        method == Method::Pose || (pose_file.is_file() && options.encoder_from.is_none());
    let pose_data: Option<PoseTensors> = if want_poses {
        Some(poses::load(&pose_file, task, &config.encoder)?)
    } else {
        None
    };
    let episodes: Option<Dataset> = if method == Method::Pose {
        None
    } else {
        let sel = if method == Method::Morel {
            Selection::All
        } else {
            Selection::Demos
        };
        Some(Dataset::load(data_dir, task, &config.encoder, sel)?)
    };
    let horizon = match (&episodes, method) {
        (Some(d), Method::BcOpen | Method::Ndp) => d.horizon()?,
        (Some(d), _) => d.episodes[0].actions.len(),
        (None, _) => 0,
    };
    let mut data_hasher = blake3::Hasher::new();
    if let Some(d) = &episodes {
        data_hasher.update(d.digest.as_bytes());
    }
    if let Some(p) = &pose_data {
        data_hasher.update(p.digest.as_bytes());
    }
    let spec = ModelSpec {
        method,
        task,
        horizon,
        config: config.clone(),
    };
    let model = Model::new(spec, device);
    if let Some(from) = &options.encoder_from {
        let h = take_encoder(&model, from, task)?;
        data_hasher.update(h.as_bytes());
    }
    let data_hash = data_hasher.finalize().to_hex().to_string();
    let code_hash = identity::code_hash(method, &config.preset);
    let config_hash = identity::config_hash(&config);
    let mut norm = match &episodes {
        Some(d) => NormStats::new(d.action_stats(), d.joint_stats()),
        None => NormStats::new(Affine::std_of(&[]), Affine::std_of(&[])),
    };
    if let Some(p) = &pose_data {
        // The learnable bias starts at the mean training position.
        let mean = p.targets.mean_dim(0, false, Kind::Float).to_device(device);
        tch::no_grad(|| {
            let mut b = model.pose.bias.shallow_clone();
            b.copy_(&mean);
        });
    }

    // Resume.
    let stages = plan(method, &config, pose_data.is_some());
    let total: usize = stages.iter().map(|s| s.1).sum();
    let mut done = 0usize;
    let mut resumed_after = None;
    let mut last_loss = f64::NAN;
    if let Some(dir) = checkpoint::resolve(out_dir)? {
        let ck = Checkpoint::open(&dir)?;
        for (found, expected) in [
            (ck.meta.config_hash.to_hex(), config_hash.to_hex()),
            (ck.meta.code_hash.to_hex(), code_hash.to_hex()),
            (ck.meta.data_hash.clone(), data_hash.clone()),
        ] {
            if found != expected {
                return Err(BaselineError::ResumeMismatch {
                    path: dir.clone(),
                    found,
                    expected,
                });
            }
        }
        ck.expect(Some(task), Some(method))?;
        checkpoint::load_weights(&model, &dir.join(checkpoint::WEIGHTS))?;
        norm = ck.norm.clone();
        done = ck.meta.epoch;
        last_loss = ck.meta.last_loss;
        resumed_after = Some(done);
        if ck.meta.complete {
            return Ok(TrainSummary {
                checkpoint: dir,
                identity: MethodIdentity {
                    code_hash,
                    config_hash,
                    weights_hash: ck.weights_hash,
                },
                epochs_run: 0,
                resumed_after,
                losses: vec![],
                samples_per_s: 0.0,
                seconds: started.elapsed().as_secs_f64(),
            });
        }
    }

    let data = Data {
        episodes: episodes.as_ref(),
        poses: pose_data.as_ref(),
        seed: options.seed,
    };
    let mut losses = Vec::new();
    let mut epochs_run = 0usize;
    let mut samples = 0usize;
    let mut train_secs = 0.0;
    let mut last_dir = None;
    let mut begin = 0usize;
    let mut states = Vec::new();
    for (stage, epochs) in stages {
        let end = begin + epochs;
        if end <= done {
            begin = end;
            continue;
        }
        if matches!(stage, Stage::MorelDynamics | Stage::MorelReward) {
            let d = episodes
                .as_ref()
                .ok_or_else(|| BaselineError::NoData("episodes".into()))?;
            states = stages::morel_states(&model, d, &norm);
            if stage == Stage::MorelDynamics || norm.morel.is_none() {
                let keep = norm
                    .morel
                    .as_ref()
                    .map(|m| (m.max_discrepancy, m.threshold));
                let mut st = stages::morel_stats(d, &norm, &states, device);
                if let Some((m, t)) = keep.filter(|_| stage == Stage::MorelReward) {
                    st.max_discrepancy = m;
                    st.threshold = t;
                }
                norm.morel = Some(st);
            }
        }
        let mut opt = stages::optimizer(&model, stage, &config)?;
        let mut first = None;
        for e in begin.max(done)..end {
            let t0 = Instant::now();
            let (loss, n) = stages::epoch(&model, &norm, &mut opt, stage, e, &data, &states)?;
            let dt = t0.elapsed().as_secs_f64();
            train_secs += dt;
            samples += n;
            epochs_run += 1;
            first.get_or_insert(loss);
            last_loss = loss;
            done = e + 1;
            if stage == Stage::MorelDynamics && done == end {
                let d = episodes
                    .as_ref()
                    .ok_or_else(|| BaselineError::NoData("episodes".into()))?;
                let max = stages::max_discrepancy(&model, d, &norm, &states)?;
                if let Some(st) = norm.morel.as_mut() {
                    st.max_discrepancy = max;
                    st.threshold = max / config.morel.pessimism;
                }
            }
            progress(&Progress {
                stage: stage.name(),
                epoch: done,
                total_epochs: total,
                loss,
                samples_per_s: n as f64 / dt.max(1e-9),
            });
            let stop = options.stop_after.is_some_and(|n| epochs_run >= n);
            if done.is_multiple_of(config.checkpoint_every) || done == total || stop {
                let meta = CheckpointMeta {
                    format_version: CHECKPOINT_FORMAT_VERSION,
                    method,
                    task,
                    code_hash,
                    config_hash,
                    data_hash: data_hash.clone(),
                    seed: options.seed,
                    epoch: done,
                    total_epochs: total,
                    complete: done == total,
                    last_loss,
                };
                last_dir = Some(checkpoint::save(out_dir, &model, &norm, &meta)?);
            }
            if stop {
                break;
            }
        }
        if let Some(f) = first {
            losses.push((stage.name().to_owned(), f, last_loss));
        }
        begin = end;
        if options.stop_after.is_some_and(|n| epochs_run >= n) {
            break;
        }
    }
    let dir = match last_dir {
        Some(d) => d,
        None => {
            // Zero-epoch plan: still write the (untrained) network, so it can be loaded.
            let meta = CheckpointMeta {
                format_version: CHECKPOINT_FORMAT_VERSION,
                method,
                task,
                code_hash,
                config_hash,
                data_hash,
                seed: options.seed,
                epoch: done,
                total_epochs: total,
                complete: done == total,
                last_loss,
            };
            checkpoint::save(out_dir, &model, &norm, &meta)?
        }
    };
    let ck = Checkpoint::open(&dir)?;
    Ok(TrainSummary {
        checkpoint: dir,
        identity: MethodIdentity {
            code_hash,
            config_hash,
            weights_hash: ck.weights_hash,
        },
        epochs_run,
        resumed_after,
        losses,
        samples_per_s: samples as f64 / train_secs.max(1e-9),
        seconds: started.elapsed().as_secs_f64(),
    })
}
