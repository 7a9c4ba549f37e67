//! `rb2 stats plackett-luce`: a Plackett-Luce fit with ties, printed as JSON with the field
//! names of the conformance fixtures' `fits[]` entries.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use rb2_ranker::plackett_luce::{NormalPrior, PlOptions, Rankings, fit, fit_normal_prior};
use serde_json::{Value, json};

#[derive(Debug, Args)]
pub struct PlackettLuceArgs {
    /// JSON object with `items`, `rankings` (ordered tie groups, best first) and `weights`
    /// (null or one per ranking); other fields are ignored.
    #[arg(long)]
    pub input: PathBuf,
    /// Pseudo-rankings per item against a hypothetical item of log-worth 0 (0 = plain MLE).
    #[arg(long, default_value_t = 0.0)]
    pub npseudo: f64,
    /// Skip the covariance: only the estimates and likelihoods are printed (the `*_se` fields
    /// and `quasi` are left out), which saves the O(n^3) inverse on large item sets.
    #[arg(long)]
    pub no_vcov: bool,
    /// A multivariate normal prior on the log-worths, as R PlackettLuce's `normal =
    /// list(mu, Sigma)`: a JSON file `{"mu": {ITEM: m, ...}, "Sigma": {ITEM: {ITEM: s, ...},
    /// ...}}` keyed by item name (every item needs its mean and variance; an off-diagonal
    /// entry left out is 0; Sigma must be symmetric positive definite). The fit is then the
    /// posterior mode (MAP): the prior is on the unconstrained log-worths log(alpha), so it
    /// also fixes their level (printed as `log_worth_raw`) and the network need not be
    /// connected. `loglik`, deviance, AIC and df are the data's at the mode, `logposterior`
    /// adds the prior term -(theta-mu)' Sigma^-1 (theta-mu)/2; the SEs come from the data
    /// information plus Sigma^-1, referenced to the first item as R's `vcov()` does.
    /// Replaces pseudo-rankings (--npseudo must be 0). Example, R's `list(mu = rep(0, 2),
    /// Sigma = diag(9, 2))`: {"mu": {"a": 0, "b": 0}, "Sigma": {"a": {"a": 9}, "b": {"b": 9}}}
    #[arg(long, value_name = "FILE")]
    pub normal_prior: Option<PathBuf>,
}

/// An integral count as a JSON integer, otherwise as a float (weights may be fractional).
fn count(x: f64) -> Value {
    if x.fract() == 0.0 && x.abs() < 9.0e15 {
        json!(x as i64)
    } else {
        json!(x)
    }
}

pub fn run(args: PlackettLuceArgs) -> anyhow::Result<()> {
    let bytes =
        std::fs::read(&args.input).with_context(|| format!("reading {}", args.input.display()))?;
    // Straight into the compact ranking set (no JSON tree, no strings per ranking entry).
    let set: Rankings = serde_json::from_slice(&bytes).with_context(|| {
        format!(
            "parsing {} (want items, rankings, weights)",
            args.input.display()
        )
    })?;
    drop(bytes);
    let opts = PlOptions {
        npseudo: args.npseudo,
        vcov: !args.no_vcov,
        quasi: !args.no_vcov,
        ..PlOptions::default()
    };
    let (f, prior) = match &args.normal_prior {
        None => (fit(&set, &opts)?, None),
        Some(path) => {
            let bytes =
                std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
            let prior: NormalPrior = serde_json::from_slice(&bytes).with_context(|| {
                format!(
                    "parsing {} (want {{\"mu\": {{item: mean}}, \"Sigma\": {{item: {{item: covariance}}}}}})",
                    path.display()
                )
            })?;
            let pf = fit_normal_prior(&set, &opts, &prior)?;
            (pf.fit, Some((pf.log_worth_raw, pf.logposterior)))
        }
    };
    drop(set);
    let mut out = json!({
        "npseudo": f.npseudo,
        "tie_orders": f.tie_orders,
        "log_worth_ref_first": f.log_worth_ref_first,
        "log_worth_ref_first_se": f.log_worth_ref_first_se,
        "log_worth_centred": f.log_worth_centred,
        "log_worth_centred_se": f.log_worth_centred_se,
        "worth": f.worth,
        "worth_se": f.worth_se,
        "log_delta": f.log_delta,
        "log_delta_se": f.log_delta_se,
        "loglik": f.loglik,
        "null_loglik": f.null_loglik,
        "deviance": f.deviance,
        "aic": f.aic,
        "rank": f.rank,
        "df_null": count(f.df_null),
        "df_residual": count(f.df_residual),
        "iter": f.iterations,
        "quasi": f.quasi,
        "order_by_worth": f.order_by_worth,
    });
    if let (Some((raw, logp)), Some(o)) = (prior, out.as_object_mut()) {
        o.insert("log_worth_raw".into(), json!(raw));
        o.insert("logposterior".into(), json!(logp));
    }
    if args.no_vcov
        && let Some(o) = out.as_object_mut()
    {
        for key in [
            "log_worth_ref_first_se",
            "log_worth_centred_se",
            "worth_se",
            "log_delta_se",
            "quasi",
        ] {
            o.remove(key);
        }
    }
    crate::cmd::print_json(&out)?;
    Ok(())
}
