//! MOReL's planner: MPPI in the pessimistic learned MDP, seeded with the BC policy.
//!
//! Each control step: the nominal plan (the previous plan shifted by one step, its first
//! action replaced by BC-Closed's action for the current observation; BC's action repeated at
//! an episode's start) is perturbed by `paths − 1` filtered Gaussian noise sequences
//! (`u_t = filter · u_{t−1} + (1 − filter) · ε_t`, ε ~ N(0, noise_std²), normalised action
//! units) plus the unperturbed nominal. Every path is rolled out in the ensemble (path i uses
//! model i mod M for its next state); a path halts at the first step (after `min_rollout`)
//! where the ensemble's discrepancy exceeds the USAD threshold, earning −`halt_penalty`
//! there and nothing after (the HALT state). Otherwise the reward is the reward model's
//! probability that the task is solved. Scores `S_i = Σ γ^t r_t` weight the paths by
//! `exp(κ (S_i − max S))`; the weighted mean plan is kept and its first action sent.

use rand_chacha::ChaCha8Rng;
use tch::{Kind, Tensor};

use crate::config::MorelConfig;
use crate::data::norm::MorelStats;
use crate::model::{DOF, MorelParts};
use crate::train::stages::{discrepancy, tensor};

/// The ensemble's layers stacked for batched matrix products: one `bmm` per layer for all
/// members instead of one small matmul per member (the planner is dispatch-bound).
struct Stacked {
    w: [Tensor; 3],
    b: [Tensor; 3],
}

impl Stacked {
    fn new(parts: &MorelParts) -> Stacked {
        let layer = |f: &dyn Fn(&crate::model::Mlp) -> &tch::nn::Linear| {
            let ws: Vec<Tensor> = parts
                .models
                .iter()
                .map(|m| f(m).ws.transpose(0, 1))
                .collect();
            let bs: Vec<Tensor> = parts
                .models
                .iter()
                .map(|m| match &f(m).bs {
                    Some(b) => b.unsqueeze(0),
                    None => Tensor::zeros([1, f(m).ws.size()[0]], (Kind::Float, f(m).ws.device())),
                })
                .collect();
            (Tensor::stack(&ws, 0), Tensor::stack(&bs, 0))
        };
        let (w1, b1) = layer(&|m| &m.l1);
        let (w2, b2) = layer(&|m| &m.l2);
        let (w3, b3) = layer(&|m| &m.l3);
        Stacked {
            w: [w1, w2, w3],
            b: [b1, b2, b3],
        }
    }

    /// `[K, I]` → every member's output `[M, K, O]`.
    fn forward(&self, x: &Tensor) -> Tensor {
        let m = self.w[0].size()[0];
        let h = x.unsqueeze(0).expand([m, -1, -1], false).bmm(&self.w[0]) + &self.b[0];
        let h = h.relu().bmm(&self.w[1]) + &self.b[1];
        h.relu().bmm(&self.w[2]) + &self.b[2]
    }
}

/// What every MPPI step of one policy reuses: the stacked ensemble and the normalisation
/// tensors, built once at load (rebuilding them each step cost more than the rollouts of a
/// small ensemble: `cargo bench -p rb2-baselines --bench inference`, BENCHMARKS.md).
pub struct Planner {
    ensemble: Stacked,
    delta: (Tensor, Tensor),
    state: (Tensor, Tensor),
    action: (Tensor, Tensor),
    threshold: f64,
}

impl Planner {
    pub fn new(parts: &MorelParts, st: &MorelStats, dev: tch::Device) -> Planner {
        Planner {
            ensemble: Stacked::new(parts),
            delta: (tensor(&st.delta.mean, dev), tensor(&st.delta.scale, dev)),
            state: (tensor(&st.state.mean, dev), tensor(&st.state.scale, dev)),
            action: (tensor(&st.action.mean, dev), tensor(&st.action.scale, dev)),
            threshold: st.threshold,
        }
    }

    /// One MPPI step. `s0 [S]` the current state, `nominal [H, 7]` normalised actions.
    /// Returns the new plan `[H, 7]`.
    pub fn plan(
        &self,
        parts: &MorelParts,
        cfg: &MorelConfig,
        s0: &Tensor,
        nominal: &Tensor,
        rng: &mut ChaCha8Rng,
    ) -> Tensor {
        let dev = s0.device();
        let (k, h) = (cfg.paths as i64, cfg.horizon as i64);
        // Filtered noise, drawn in Rust from the episode's seeded stream.
        let mut noise = vec![0f32; (k * h * DOF) as usize];
        for p in 1..k as usize {
            let mut u = [0.0f64; DOF as usize];
            for t in 0..h as usize {
                for (j, uj) in u.iter_mut().enumerate() {
                    let e = cfg.noise_std * rb2_robot::collect::gaussian(rng);
                    *uj = cfg.filter * *uj + (1.0 - cfg.filter) * e;
                    noise[(p * h as usize + t) * DOF as usize + j] = *uj as f32;
                }
            }
        }
        let actions = nominal.unsqueeze(0)
            + Tensor::from_slice(&noise)
                .to_device(dev)
                .reshape([k, h, DOF]);
        let m = parts.models.len() as i64;
        let pick = Tensor::arange(k, (Kind::Int64, dev)).remainder(m);
        let mut s = s0.unsqueeze(0).repeat([k, 1]);
        let mut score = Tensor::zeros([k], (Kind::Float, dev));
        let mut alive = Tensor::ones([k], (Kind::Float, dev));
        let (dmean, dscale) = (&self.delta.0, &self.delta.1);
        let (smean, sscale) = (&self.state.0, &self.state.1);
        let (amean, ascale) = (&self.action.0, &self.action.1);
        for t in 0..h {
            let a = actions.select(1, t);
            let sn = (&s - smean) / sscale;
            let x = Tensor::cat(&[sn, (a - amean) / ascale], 1);
            let preds = self.ensemble.forward(&x);
            let disc = discrepancy(&preds);
            // preds [M, K, S] → the chosen member per path.
            let chosen = preds
                .permute([1, 0, 2])
                .gather(
                    1,
                    &pick
                        .reshape([k, 1, 1])
                        .expand([k, 1, preds.size()[2]], false),
                    false,
                )
                .squeeze_dim(1);
            s = &s + chosen * dscale + dmean;
            let r = parts
                .reward
                .forward(&((&s - smean) / sscale))
                .sigmoid()
                .squeeze_dim(1);
            let halts = if (t as usize) + 1 >= cfg.min_rollout {
                disc.gt(self.threshold).to_kind(Kind::Float) * &alive
            } else {
                Tensor::zeros([k], (Kind::Float, dev))
            };
            let still = &alive - &halts;
            let g = cfg.gamma.powi(t as i32);
            score += (r * &still - &halts * cfg.halt_penalty) * g;
            alive = still;
        }
        let best = score.max();
        let w = ((score - best) * cfg.kappa).exp();
        let w = &w / w.sum(Kind::Float);
        (actions * w.reshape([k, 1, 1])).sum_dim_intlist(&[0i64][..], false, Kind::Float)
    }
}

/// One MPPI step building the planner's tensors afresh (what every step did before
/// [`Planner`]; kept for the benchmark's old-vs-new ratio).
pub fn plan(
    parts: &MorelParts,
    st: &MorelStats,
    cfg: &MorelConfig,
    s0: &Tensor,
    nominal: &Tensor,
    rng: &mut ChaCha8Rng,
) -> Tensor {
    Planner::new(parts, st, s0.device()).plan(parts, cfg, s0, nominal, rng)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::TrainConfig;
    use crate::method::Method;
    use crate::model::{Model, ModelSpec};
    use rb2_protocol::task::Task;

    #[test]
    fn the_stacked_ensemble_equals_its_members() {
        let spec = ModelSpec {
            method: Method::Morel,
            task: Task::Zipping,
            horizon: 5,
            config: TrainConfig::tiny(),
        };
        let model = Model::new(spec.clone(), tch::Device::Cpu);
        let parts = model.morel.as_ref().unwrap();
        let x = Tensor::randn([6, spec.state_dim() + 7], (Kind::Float, tch::Device::Cpu));
        let stacked = Stacked::new(parts).forward(&x);
        for (i, f) in parts.models.iter().enumerate() {
            let d = (stacked.get(i as i64) - f.forward(&x))
                .abs()
                .max()
                .double_value(&[]);
            assert!(d < 1e-5, "member {i}: {d}");
        }
    }
}
