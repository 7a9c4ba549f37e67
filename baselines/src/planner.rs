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
use crate::train::stages::{discrepancy, dyn_input, state_input, tensor};

/// One MPPI step. `s0 [S]` the current state, `nominal [H, 7]` normalised actions. Returns the
/// new plan `[H, 7]`.
pub fn plan(
    parts: &MorelParts,
    st: &MorelStats,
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
    let (dmean, dscale) = (tensor(&st.delta.mean, dev), tensor(&st.delta.scale, dev));
    for t in 0..h {
        let a = actions.select(1, t);
        let x = dyn_input(&s, &a, st, dev);
        let preds = Tensor::stack(
            &parts
                .models
                .iter()
                .map(|f| f.forward(&x))
                .collect::<Vec<_>>(),
            0,
        );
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
        s = &s + chosen * &dscale + &dmean;
        let r = parts
            .reward
            .forward(&state_input(&s, st, dev))
            .sigmoid()
            .squeeze_dim(1);
        let halts = if (t as usize) + 1 >= cfg.min_rollout {
            disc.gt(st.threshold).to_kind(Kind::Float) * &alive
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
