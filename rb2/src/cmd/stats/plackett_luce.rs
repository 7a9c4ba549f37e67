//! `rb2 stats plackett-luce`: a Plackett-Luce fit with ties, printed as JSON with the field
//! names of the conformance fixtures' `fits[]` entries.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use rb2_ranker::plackett_luce::{PlInput, PlOptions, fit_input};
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
    let text = std::fs::read_to_string(&args.input)
        .with_context(|| format!("reading {}", args.input.display()))?;
    let input: PlInput = serde_json::from_str(&text).with_context(|| {
        format!(
            "parsing {} (want items, rankings, weights)",
            args.input.display()
        )
    })?;
    let opts = PlOptions {
        npseudo: args.npseudo,
        ..PlOptions::default()
    };
    let f = fit_input(&input, &opts)?;
    let out = json!({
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
    crate::cmd::print_json(&out)?;
    Ok(())
}
