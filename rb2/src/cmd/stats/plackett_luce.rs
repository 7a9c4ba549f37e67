//! `rb2 stats plackett-luce`: a Plackett-Luce fit with ties, printed as JSON with the field
//! names of the conformance fixtures' `fits[]` entries.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use rb2_ranker::plackett_luce::{PlOptions, Rankings, fit};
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
    let f = fit(&set, &opts)?;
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
