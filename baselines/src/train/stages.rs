//! One epoch of each training stage. Every function returns the epoch's mean loss and the
//! number of samples it consumed.

use tch::nn::{self, OptimizerConfig};
use tch::{Kind, Reduction, Tensor};

use super::batch::{batches, images, rows};
use crate::config::{StageConfig, TrainConfig};
use crate::data::dataset::Dataset;
use crate::data::norm::{MorelStats, NormStats};
use crate::data::poses::PoseTensors;
use crate::data::shuffle::{permutation, rng};
use crate::error::BaselineError;
use crate::model::{DOF, Model};

/// A stage of a training plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    Pose,
    BcClosed,
    BcOpen,
    Ndp,
    BcLstm,
    MorelDynamics,
    MorelReward,
}

impl Stage {
    pub fn name(self) -> &'static str {
        match self {
            Stage::Pose => "pose",
            Stage::BcClosed => "bc-closed",
            Stage::BcOpen => "bc-open",
            Stage::Ndp => "ndp",
            Stage::BcLstm => "bc-lstm",
            Stage::MorelDynamics => "morel-dynamics",
            Stage::MorelReward => "morel-reward",
        }
    }

    pub fn config(self, c: &TrainConfig) -> &StageConfig {
        match self {
            Stage::Pose => &c.pose,
            Stage::BcClosed => &c.bc_closed,
            Stage::BcOpen => &c.bc_open,
            Stage::Ndp => &c.ndp,
            Stage::BcLstm => &c.bc_lstm,
            Stage::MorelDynamics => &c.morel.dynamics,
            Stage::MorelReward => &c.morel.reward,
        }
    }
}

/// What the stages read.
pub struct Data<'a> {
    pub episodes: Option<&'a Dataset>,
    pub poses: Option<&'a PoseTensors>,
    pub seed: u64,
}

fn need<'a, T>(x: Option<&'a T>, what: &str) -> Result<&'a T, BaselineError> {
    x.ok_or_else(|| BaselineError::NoData(format!("this stage needs {what}")))
}

fn missing(what: &str) -> BaselineError {
    BaselineError::Config(format!("the network has no {what} head"))
}

/// The optimiser of `stage`.
pub fn optimizer(
    model: &Model,
    stage: Stage,
    cfg: &TrainConfig,
) -> Result<nn::Optimizer, BaselineError> {
    let lr = stage.config(cfg).lr;
    let vs = match (stage, &model.morel) {
        (Stage::MorelDynamics, Some(m)) => &m.vs_dyn,
        (Stage::MorelReward, Some(m)) => &m.vs_rew,
        (Stage::MorelDynamics | Stage::MorelReward, None) => return Err(missing("MOReL")),
        _ => &model.vs,
    };
    Ok(nn::Adam::default().build(vs, lr)?)
}

/// Runs epoch `epoch` of `stage`; `states` are MOReL's per-episode states (for its stages).
pub fn epoch(
    model: &Model,
    norm: &NormStats,
    opt: &mut nn::Optimizer,
    stage: Stage,
    epoch: usize,
    data: &Data<'_>,
    states: &[Tensor],
) -> Result<(f64, usize), BaselineError> {
    let cfg = &model.spec.config;
    let dev = model.device;
    let sc = stage.config(cfg);
    let mut r = rng(data.seed, epoch, stage as u64);
    let mut aug_rng = rng(data.seed, epoch, 100 + stage as u64);
    let aug = &cfg.augment;
    let (mut sum, mut n_batches, mut samples) = (0.0, 0usize, 0usize);
    let mut step = |loss: Tensor, n: usize, opt: &mut nn::Optimizer| -> Result<(), BaselineError> {
        opt.backward_step(&loss);
        let v = loss.double_value(&[]);
        if !v.is_finite() {
            return Err(BaselineError::Diverged {
                stage: stage.name().into(),
                loss: v,
            });
        }
        sum += v;
        n_batches += 1;
        samples += n;
        Ok(())
    };
    match stage {
        Stage::Pose => {
            let p = need(data.poses, "pose pairs")?;
            let n = p.targets.size()[0] as usize;
            for b in batches(&permutation(n, &mut r), sc.batch) {
                let idx = Tensor::from_slice(&b.iter().map(|&i| i as i64).collect::<Vec<_>>());
                let x = images(
                    &p.frames.index_select(0, &idx),
                    dev,
                    Some((aug, &mut aug_rng)),
                );
                let y = p.targets.index_select(0, &idx).to_device(dev);
                let pred = model.pose.forward(&model.features(&x));
                step(pred.smooth_l1_loss(&y, Reduction::Mean, 1.0), b.len(), opt)?;
            }
        }
        Stage::BcClosed => {
            let d = need(data.episodes, "episodes")?;
            // Imitation reads the clean demonstrations only (MOReL's data set also holds
            // noisy demos and random interaction, for its dynamics model).
            let all: Vec<(usize, usize)> = d
                .episodes
                .iter()
                .enumerate()
                .filter(|(_, ep)| ep.meta.policy == "expert")
                .flat_map(|(e, ep)| (0..ep.actions.len()).map(move |t| (e, t)))
                .collect();
            if all.is_empty() {
                return Err(BaselineError::NoData("no expert demonstrations".into()));
            }
            for b in batches(&permutation(all.len(), &mut r), sc.batch) {
                let at: Vec<(usize, usize)> = b.iter().map(|&i| all[i]).collect();
                let x = images(&d.frames_at(&at), dev, Some((aug, &mut aug_rng)));
                let acts: Vec<[f64; 7]> =
                    at.iter().map(|&(e, t)| d.episodes[e].actions[t]).collect();
                let y = rows(&acts, Some(&norm.action), dev);
                let pred = model.bc(&model.features(&x)).ok_or_else(|| missing("BC"))?;
                step(pred.smooth_l1_loss(&y, Reduction::Mean, 1.0), b.len(), opt)?;
            }
        }
        Stage::BcOpen | Stage::Ndp => {
            let d = need(data.episodes, "episodes")?;
            let h = model.spec.horizon;
            for b in batches(&permutation(d.episodes.len(), &mut r), sc.batch) {
                let at: Vec<(usize, usize)> = b.iter().map(|&e| (e, 0)).collect();
                let x = images(&d.frames_at(&at), dev, Some((aug, &mut aug_rng)));
                let feat = model.features(&x);
                let bs = b.len() as i64;
                let loss = if stage == Stage::BcOpen {
                    let acts: Vec<[f64; 7]> = b
                        .iter()
                        .flat_map(|&e| d.episodes[e].actions[..h].to_vec())
                        .collect();
                    let y = rows(&acts, Some(&norm.action), dev).reshape([bs, -1]);
                    let pred = model.bc(&feat).ok_or_else(|| missing("BC"))?;
                    pred.smooth_l1_loss(&y, Reduction::Mean, 1.0)
                } else {
                    let acts: Vec<[f64; 7]> = b
                        .iter()
                        .flat_map(|&e| d.episodes[e].actions[..h].to_vec())
                        .collect();
                    let y = rows(&acts, None, dev).reshape([bs, h as i64, DOF]);
                    let q0: Vec<[f64; 7]> = b.iter().map(|&e| d.episodes[e].joints[0]).collect();
                    let traj = model
                        .ndp(&feat, &rows(&q0, None, dev))
                        .ok_or_else(|| missing("NDP"))?;
                    traj.mse_loss(&y, Reduction::Mean)
                };
                step(loss, b.len(), opt)?;
            }
        }
        Stage::BcLstm => {
            let d = need(data.episodes, "episodes")?;
            let l = cfg.snippet;
            let starts: Vec<(usize, usize)> = d
                .episodes
                .iter()
                .enumerate()
                .flat_map(|(e, ep)| {
                    let n = ep.actions.len();
                    (0..n.saturating_sub(l) + usize::from(n >= l))
                        .step_by(cfg.snippet_stride)
                        .map(move |s| (e, s))
                })
                .collect();
            if starts.is_empty() {
                return Err(BaselineError::NoData(format!(
                    "episodes shorter than a snippet of {l}"
                )));
            }
            for b in batches(&permutation(starts.len(), &mut r), sc.batch) {
                let at: Vec<(usize, usize)> = b
                    .iter()
                    .flat_map(|&i| {
                        let (e, s) = starts[i];
                        (s..s + l).map(move |t| (e, t))
                    })
                    .collect();
                let x = images(&d.frames_at(&at), dev, Some((aug, &mut aug_rng)));
                let bs = b.len() as i64;
                let feat = model.features(&x).reshape([bs, l as i64, -1]);
                let acts: Vec<[f64; 7]> =
                    at.iter().map(|&(e, t)| d.episodes[e].actions[t]).collect();
                let y = rows(&acts, Some(&norm.action), dev).reshape([bs, l as i64, DOF]);
                let (pred, _) = model.lstm(&feat, None).ok_or_else(|| missing("LSTM"))?;
                step(pred.smooth_l1_loss(&y, Reduction::Mean, 1.0), b.len(), opt)?;
            }
        }
        Stage::MorelDynamics => {
            let d = need(data.episodes, "episodes")?;
            let m = model.morel.as_ref().ok_or_else(|| missing("MOReL"))?;
            let st = norm
                .morel
                .as_ref()
                .ok_or_else(|| missing("MOReL statistics"))?;
            let (s, a, s1) = transitions(d, norm, states, dev);
            let n = s.size()[0] as usize;
            let perms: Vec<Vec<usize>> = (0..m.models.len())
                .map(|k| permutation(n, &mut rng(data.seed, epoch, 200 + k as u64)))
                .collect();
            for start in (0..n).step_by(sc.batch.max(1)) {
                let end = (start + sc.batch).min(n);
                let mut loss = Tensor::zeros([], (Kind::Float, dev));
                for (k, f) in m.models.iter().enumerate() {
                    let idx: Vec<i64> = perms[k][start..end].iter().map(|&i| i as i64).collect();
                    let idx = Tensor::from_slice(&idx).to_device(dev);
                    let (sb, ab, s1b) = (
                        s.index_select(0, &idx),
                        a.index_select(0, &idx),
                        s1.index_select(0, &idx),
                    );
                    let x = dyn_input(&sb, &ab, st, dev);
                    let target =
                        (s1b - &sb - tensor(&st.delta.mean, dev)) / tensor(&st.delta.scale, dev);
                    loss += f.forward(&x).mse_loss(&target, Reduction::Mean);
                }
                step(loss, end - start, opt)?;
            }
        }
        Stage::MorelReward => {
            let d = need(data.episodes, "episodes")?;
            let m = model.morel.as_ref().ok_or_else(|| missing("MOReL"))?;
            let st = norm
                .morel
                .as_ref()
                .ok_or_else(|| missing("MOReL statistics"))?;
            let s = Tensor::cat(states, 0);
            let labels: Vec<f32> = d
                .episodes
                .iter()
                .flat_map(|ep| {
                    let k = ep.success_step.map_or(usize::MAX, |k| k as usize);
                    (0..=ep.actions.len()).map(move |t| f32::from(u8::from(t >= k)))
                })
                .collect();
            let y = Tensor::from_slice(&labels).to_device(dev).reshape([-1, 1]);
            let n = labels.len();
            for b in batches(&permutation(n, &mut r), sc.batch) {
                let idx = Tensor::from_slice(&b.iter().map(|&i| i as i64).collect::<Vec<_>>())
                    .to_device(dev);
                let x = state_input(&s.index_select(0, &idx), st, dev);
                let logit = m.reward.forward(&x);
                let loss = logit.binary_cross_entropy_with_logits::<Tensor>(
                    &y.index_select(0, &idx),
                    None,
                    None,
                    Reduction::Mean,
                );
                step(loss, b.len(), opt)?;
            }
        }
    }
    Ok((sum / n_batches.max(1) as f64, samples))
}

/// A float tensor of `v` on `dev`.
pub fn tensor(v: &[f64], dev: tch::Device) -> Tensor {
    Tensor::from_slice(&v.iter().map(|x| *x as f32).collect::<Vec<_>>()).to_device(dev)
}

/// Normalised state input.
pub fn state_input(s: &Tensor, st: &MorelStats, dev: tch::Device) -> Tensor {
    (s - tensor(&st.state.mean, dev)) / tensor(&st.state.scale, dev)
}

/// Dynamics-model input: normalised state and action.
pub fn dyn_input(s: &Tensor, a: &Tensor, st: &MorelStats, dev: tch::Device) -> Tensor {
    let an = (a - tensor(&st.action.mean, dev)) / tensor(&st.action.scale, dev);
    Tensor::cat(&[state_input(s, st, dev), an], 1)
}

/// MOReL's states of every episode: `[T + 1, 7 + F]` each, the normalised joints then the
/// encoder's features (no augmentation, no gradient).
pub fn morel_states(model: &Model, d: &Dataset, norm: &NormStats) -> Vec<Tensor> {
    let dev = model.device;
    tch::no_grad(|| {
        d.episodes
            .iter()
            .map(|ep| {
                let n = ep.frames.size()[0];
                let mut feats = Vec::new();
                let mut i = 0;
                while i < n {
                    let k = (n - i).min(64);
                    let x = images(&ep.frames.narrow(0, i, k), dev, None);
                    feats.push(model.features(&x));
                    i += k;
                }
                let q = rows(&ep.joints, Some(&norm.joints), dev);
                Tensor::cat(&[q, Tensor::cat(&feats, 0)], 1)
            })
            .collect()
    })
}

/// (s, a, s') of every step, actions normalised by the action statistics.
pub fn transitions(
    d: &Dataset,
    norm: &NormStats,
    states: &[Tensor],
    dev: tch::Device,
) -> (Tensor, Tensor, Tensor) {
    let mut s = Vec::new();
    let mut s1 = Vec::new();
    let mut a = Vec::new();
    for (ep, st) in d.episodes.iter().zip(states) {
        let t = ep.actions.len() as i64;
        s.push(st.narrow(0, 0, t));
        s1.push(st.narrow(0, 1, t));
        a.push(rows(&ep.actions, Some(&norm.action), dev));
    }
    (Tensor::cat(&s, 0), Tensor::cat(&a, 0), Tensor::cat(&s1, 0))
}

fn to_rows(t: &Tensor) -> Vec<Vec<f64>> {
    let t = t.to_device(tch::Device::Cpu).to_kind(Kind::Double);
    let (n, d) = t.size2().unwrap_or((0, 0));
    let flat: Vec<f64> = Vec::try_from(t.reshape([-1])).unwrap_or_default();
    (0..n as usize)
        .map(|i| flat[i * d as usize..(i + 1) * d as usize].to_vec())
        .collect()
}

/// MOReL's normalisation statistics from the dataset's transitions (threshold unset).
pub fn morel_stats(
    d: &Dataset,
    norm: &NormStats,
    states: &[Tensor],
    dev: tch::Device,
) -> MorelStats {
    use crate::data::norm::Affine;
    let (s, a, s1) = transitions(d, norm, states, dev);
    MorelStats {
        state: Affine::mad_of(&to_rows(&Tensor::cat(states, 0))),
        action: Affine::mad_of(&to_rows(&a)),
        delta: Affine::mad_of(&to_rows(&(s1 - &s))),
        max_discrepancy: 0.0,
        threshold: f64::INFINITY,
    }
}

/// Largest pairwise disagreement of the ensemble's predictions `[M, B, S]`, per sample:
/// `max_{i,j} ||f_i − f_j||₂`, all pairs at once by broadcasting.
pub fn discrepancy(preds: &Tensor) -> Tensor {
    let d = (preds.unsqueeze(0) - preds.unsqueeze(1))
        .square()
        .sum_dim_intlist(&[3i64][..], false, Kind::Float)
        .sqrt();
    d.amax(&[0i64, 1][..], false)
}

/// The dataset's maximum ensemble discrepancy (normalised-delta units).
pub fn max_discrepancy(
    model: &Model,
    d: &Dataset,
    norm: &NormStats,
    states: &[Tensor],
) -> Result<f64, BaselineError> {
    let m = model.morel.as_ref().ok_or_else(|| missing("MOReL"))?;
    let st = norm
        .morel
        .as_ref()
        .ok_or_else(|| missing("MOReL statistics"))?;
    let dev = model.device;
    Ok(tch::no_grad(|| {
        let (s, a, _) = transitions(d, norm, states, dev);
        let x = dyn_input(&s, &a, st, dev);
        let preds = Tensor::stack(
            &m.models.iter().map(|f| f.forward(&x)).collect::<Vec<_>>(),
            0,
        );
        discrepancy(&preds).max().double_value(&[])
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discrepancy_is_the_largest_pairwise_distance() {
        // Three models, one sample, 2-d states: (0,0), (3,4), (0,1) → pairs 5, 1, √18.
        let p = Tensor::from_slice(&[0.0f32, 0.0, 3.0, 4.0, 0.0, 1.0]).reshape([3, 1, 2]);
        let d = discrepancy(&p).double_value(&[0]);
        assert!((d - 5.0).abs() < 1e-6, "{d}");
    }
}
