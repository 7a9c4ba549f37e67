//! `rb2 stats tukey-hsd` and `rb2 stats studentized-range`: the Tukey side of the ranker as
//! JSON-in, JSON-out commands whose field names are those of the conformance fixtures.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::Args;
use rb2_ranker::hsd::{HsdInput, tukey_hsd};
use rb2_ranker::local::hsd_ranks_and_letters;
use rb2_ranker::studentized_range::StudentizedRange;
use serde::Deserialize;
use serde_json::{Map, Value, json};

#[derive(Debug, Args)]
pub struct TukeyHsdArgs {
    /// JSON object with `groups` (names, in pair order), `data` ({group: [values]}) and
    /// optionally `alpha` (default 0.05); other fields are ignored.
    #[arg(long)]
    pub input: PathBuf,
}

#[derive(Debug, Args)]
pub struct StudentizedRangeArgs {
    /// JSON object with `cdf_points` ([{q, k, df}]) and/or `quantile_points` ([{p, k, df}]);
    /// `df` is a number or "Inf". Other fields are ignored.
    #[arg(long)]
    pub input: PathBuf,
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path, want: &str) -> anyhow::Result<T> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {} (want {want})", path.display()))
}

pub fn run_tukey_hsd(args: TukeyHsdArgs) -> anyhow::Result<()> {
    let input: HsdInput = read_json(&args.input, "groups, data, alpha")?;
    let groups = input.groups()?;
    let alpha = input.alpha();
    let hsd = tukey_hsd(&groups, alpha)?;
    let (ranks, letters) = hsd_ranks_and_letters(&hsd)?;
    let names: Vec<&str> = hsd.pooled.groups.iter().map(|g| g.name.as_str()).collect();
    let by_group = |f: &dyn Fn(usize) -> Value| -> Map<String, Value> {
        names
            .iter()
            .enumerate()
            .map(|(i, n)| ((*n).to_string(), f(i)))
            .collect()
    };
    let pairs: Vec<Value> = hsd
        .pairs
        .iter()
        .map(|p| {
            json!({
                "first": names[p.first],
                "second": names[p.second],
                "diff": p.diff,
                "lwr": p.lwr,
                "upr": p.upr,
                "p_adj": p.p_adj,
                "q": p.q,
                "significant": p.p_adj < alpha,
            })
        })
        .collect();
    let out = json!({
        "groups": names,
        "alpha": alpha,
        "means": by_group(&|i| json!(hsd.pooled.groups[i].mean)),
        "sizes": by_group(&|i| json!(hsd.pooled.groups[i].n)),
        "mse": hsd.pooled.mse,
        "df_residual": hsd.pooled.df_residual,
        "qcrit": hsd.q_crit,
        "pairs": pairs,
        "ranks": by_group(&|i| json!(ranks[i])),
        "letters": by_group(&|i| json!(letters[i])),
    });
    crate::cmd::print_json(&out)?;
    Ok(())
}

#[derive(Debug, Default, Deserialize)]
struct RangeInput {
    #[serde(default)]
    cdf_points: Vec<Map<String, Value>>,
    #[serde(default)]
    quantile_points: Vec<Map<String, Value>>,
}

fn field_f64(point: &Map<String, Value>, name: &str, at: &str) -> anyhow::Result<f64> {
    point
        .get(name)
        .and_then(Value::as_f64)
        .with_context(|| format!("{at}: `{name}` must be a number"))
}

fn field_k(point: &Map<String, Value>, at: &str) -> anyhow::Result<u32> {
    point
        .get("k")
        .and_then(Value::as_u64)
        .and_then(|k| u32::try_from(k).ok())
        .with_context(|| format!("{at}: `k` must be a non-negative integer"))
}

fn field_df(point: &Map<String, Value>, at: &str) -> anyhow::Result<f64> {
    match point.get("df") {
        Some(Value::String(s)) if s.eq_ignore_ascii_case("inf") => Ok(f64::INFINITY),
        Some(v) => v
            .as_f64()
            .with_context(|| format!("{at}: `df` must be a number or \"Inf\"")),
        None => bail!("{at}: `df` is missing"),
    }
}

pub fn run_studentized_range(args: StudentizedRangeArgs) -> anyhow::Result<()> {
    let input: RangeInput = read_json(&args.input, "cdf_points, quantile_points")?;
    // One prepared distribution per (k, df): its range table is the expensive part.
    let mut cache: BTreeMap<(u32, u64), StudentizedRange> = BTreeMap::new();
    let mut dist = |k: u32, df: f64, at: &str| -> anyhow::Result<StudentizedRange> {
        if let Some(d) = cache.get(&(k, df.to_bits())) {
            return Ok(d.clone());
        }
        let d = StudentizedRange::new(k, df).with_context(|| at.to_string())?;
        cache.insert((k, df.to_bits()), d.clone());
        Ok(d)
    };
    let mut cdf_out = Vec::with_capacity(input.cdf_points.len());
    for (i, p) in input.cdf_points.iter().enumerate() {
        let at = format!("cdf_points[{i}]");
        let (q, k, df) = (field_f64(p, "q", &at)?, field_k(p, &at)?, field_df(p, &at)?);
        let cdf = dist(k, df, &at)?.cdf(q).with_context(|| at.clone())?;
        cdf_out.push(json!({ "q": p["q"], "k": k, "df": p["df"], "cdf": cdf }));
    }
    let mut q_out = Vec::with_capacity(input.quantile_points.len());
    for (i, p) in input.quantile_points.iter().enumerate() {
        let at = format!("quantile_points[{i}]");
        let (prob, k, df) = (field_f64(p, "p", &at)?, field_k(p, &at)?, field_df(p, &at)?);
        let q = dist(k, df, &at)?
            .quantile(prob)
            .with_context(|| at.clone())?;
        q_out.push(json!({ "p": p["p"], "k": k, "df": p["df"], "q": q }));
    }
    let out = json!({ "cdf_points": cdf_out, "quantile_points": q_out });
    crate::cmd::print_json(&out)?;
    Ok(())
}
