//! The studentized range's far lower tail in relative terms, against an independent
//! reference (`fixtures/studentized_range_lower_tail.json`: SciPy quadrature of the CDF
//! rewritten so that tiny values keep their digits, spot-checked with mpmath; see `_about`).
//! The quadratures are accurate in absolute terms only: at k = 3, df = 10 the CDF used to be
//! 0 for q below ~4e-12 (truth ~4.4e-24) and the p = 1e-300 quantile 4.05e-12.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types,
    clippy::print_stdout
)] // tests read their fixture files and print their worst errors

use rb2_ranker::studentized_range::{StudentizedRange, cdf, quantile};
use serde_json::Value;

fn fixture() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/studentized_range_lower_tail.json"
    );
    serde_json::from_str(&std::fs::read_to_string(path).expect("fixture")).expect("json")
}

fn df_of(v: &Value) -> f64 {
    match v {
        Value::String(s) if s == "Inf" => f64::INFINITY,
        other => other.as_f64().expect("df number"),
    }
}

/// Relative accuracy everywhere in the lower tail: the expansion at q = 0 where it reaches,
/// the quadratures (relative error up to ~1e-7 at P ~ 1e-12 for k = 10, far smaller
/// elsewhere) beyond it.
#[test]
fn lower_tail_cdf_is_accurate_in_relative_terms() {
    let fx = fixture();
    let mut worst = (0.0f64, String::new());
    let points = fx["cdf_points"].as_array().unwrap();
    assert!(points.len() >= 60);
    for p in points {
        let (q, k, df) = (
            p["q"].as_f64().unwrap(),
            u32::try_from(p["k"].as_u64().unwrap()).unwrap(),
            df_of(&p["df"]),
        );
        // The reference's log keeps its digits below f64's normal range.
        let want = p["log_cdf"].as_f64().unwrap();
        let got = cdf(q, k, df).unwrap();
        let rel = (libm::log(got) - want).abs();
        assert!(
            rel <= 2e-7,
            "k={k} df={df} q={q}: {got:e} vs e^{want} ({rel:e})"
        );
        if rel > worst.0 {
            worst = (rel, format!("k={k} df={df} q={q}"));
        }
    }
    println!(
        "lower tail: worst relative error {:e} at {}",
        worst.0, worst.1
    );
    // The case: 0 before, for q below ~4e-12.
    let c = cdf(4e-12, 3, 10.0).unwrap();
    assert!((c / 4.410_631_163_374_361e-24 - 1.0).abs() < 1e-9, "{c:e}");
}

#[test]
fn lower_tail_quantiles_are_accurate_in_relative_terms() {
    let fx = fixture();
    for p in fx["quantile_points"].as_array().unwrap() {
        let (prob, k, df, want) = (
            p["p"].as_f64().unwrap(),
            u32::try_from(p["k"].as_u64().unwrap()).unwrap(),
            df_of(&p["df"]),
            p["q"].as_f64().unwrap(),
        );
        let got = quantile(prob, k, df).unwrap();
        assert!(
            (got / want - 1.0).abs() < 1e-9,
            "k={k} df={df} p={prob:e}: {got:e} vs {want:e}"
        );
        // And back.
        let back = StudentizedRange::new(k, df).unwrap().cdf(got).unwrap();
        assert!((back / prob - 1.0).abs() < 1e-8, "{back:e} vs {prob:e}");
    }
}
