//! Studentized range CDF and quantile against the reference grid
//! (`fixtures/studentized_range_grid_public.json`: independent Gauss-Legendre reference,
//! not R's `ptukey`, which is off by up to 1e-4 at df = 2), plus closed-form and
//! property checks.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types
)] // tests and benches may panic on a broken fixture and read their fixture files

use proptest::prelude::*;
use rb2_ranker::studentized_range::{StudentizedRange, cdf, quantile};
use serde_json::Value;
use std::collections::BTreeMap;

fn fixture() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/studentized_range_grid_public.json"
    );
    serde_json::from_str(&std::fs::read_to_string(path).expect("fixture")).expect("json")
}

fn df_of(v: &Value) -> f64 {
    match v {
        Value::String(s) if s == "Inf" => f64::INFINITY,
        other => other.as_f64().expect("df number"),
    }
}

fn k_of(v: &Value) -> u32 {
    u32::try_from(v.as_u64().expect("k")).expect("k fits")
}

#[test]
fn cdf_matches_every_reference_point() {
    let fx = fixture();
    let tol = fx["tolerance"]["cdf"]["abs"].as_f64().unwrap();
    assert_eq!(tol, 1e-9);
    let points = fx["cdf_points"].as_array().unwrap();
    assert_eq!(points.len(), 196);
    let mut cache = BTreeMap::new();
    let mut worst: f64 = 0.0;
    for p in points {
        let (k, df, q) = (k_of(&p["k"]), df_of(&p["df"]), p["q"].as_f64().unwrap());
        let want = p["cdf"].as_f64().unwrap();
        let dist = cache
            .entry((k, df.to_bits()))
            .or_insert_with(|| StudentizedRange::new(k, df).unwrap());
        let got = dist.cdf(q).unwrap();
        let err = (got - want).abs();
        worst = worst.max(err);
        assert!(
            err <= tol,
            "k={k} df={df} q={q}: {got} vs {want} (err {err:e})"
        );
        let upper = dist.sf(q).unwrap();
        assert!((upper - p["sf"].as_f64().unwrap()).abs() <= tol);
    }
    eprintln!("worst cdf error over the public grid: {worst:e}");
}

#[test]
fn k2_agrees_with_the_exact_student_t_formula_in_the_fixture() {
    let fx = fixture();
    let mut n = 0;
    for p in fx["cdf_points"].as_array().unwrap() {
        if let Some(exact) = p.get("cdf_exact_k2").and_then(Value::as_f64) {
            let got = cdf(p["q"].as_f64().unwrap(), 2, df_of(&p["df"])).unwrap();
            assert!((got - exact).abs() <= 1e-12, "{p}: {got} vs {exact}");
            n += 1;
        }
    }
    assert!(n >= 30, "only {n} k = 2 points");
}

#[test]
fn quantile_matches_every_reference_point() {
    let fx = fixture();
    let tol = fx["tolerance"]["q"]["rel"].as_f64().unwrap();
    assert_eq!(tol, 1e-8);
    let points = fx["quantile_points"].as_array().unwrap();
    assert_eq!(points.len(), 84);
    let mut cache = BTreeMap::new();
    let mut worst: f64 = 0.0;
    for p in points {
        let (k, df, prob) = (k_of(&p["k"]), df_of(&p["df"]), p["p"].as_f64().unwrap());
        let want = p["q"].as_f64().unwrap();
        let got = cache
            .entry((k, df.to_bits()))
            .or_insert_with(|| StudentizedRange::new(k, df).unwrap())
            .quantile(prob)
            .unwrap();
        // The one-shot function gives the same bits.
        if prob == 0.95 {
            assert_eq!(got.to_bits(), quantile(prob, k, df).unwrap().to_bits());
        }
        let rel = (got / want - 1.0).abs();
        worst = worst.max(rel);
        assert!(
            rel <= tol,
            "k={k} df={df} p={prob}: {got} vs {want} (rel {rel:e})"
        );
    }
    eprintln!("worst quantile relative error over the public grid: {worst:e}");
}

/// Student t CDF for integer df by the finite series (Abramowitz & Stegun 26.7.3/4):
/// independent of the integrals under test.
fn student_t_cdf(t: f64, df: u32) -> f64 {
    let nu = f64::from(df);
    let theta = (t / nu.sqrt()).atan();
    let (s, c) = (theta.sin(), theta.cos());
    let a = if df % 2 == 1 {
        let mut sum = 0.0;
        if df > 1 {
            let mut term = c;
            sum = term;
            let mut j = 3;
            while j < df {
                term *= c * c * f64::from(j - 1) / f64::from(j);
                sum += term;
                j += 2;
            }
        }
        2.0 / std::f64::consts::PI * (theta + s * sum)
    } else {
        let mut term = 1.0;
        let mut sum = 1.0;
        let mut j = 2;
        while j < df {
            term *= c * c * f64::from(j - 1) / f64::from(j);
            sum += term;
            j += 2;
        }
        s * sum
    };
    0.5 + 0.5 * a
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn k2_is_twice_student_t_minus_one(q in 0.05f64..40.0, df in 1u32..200) {
        let exact = 2.0 * student_t_cdf(q / std::f64::consts::SQRT_2, df) - 1.0;
        let got = cdf(q, 2, f64::from(df)).unwrap();
        prop_assert!((got - exact).abs() <= 1e-11, "q={} df={}: {} vs {}", q, df, got, exact);
    }

    #[test]
    fn quantile_inverts_cdf(p in 0.01f64..0.999, k in 2u32..30, df in 1.0f64..500.0) {
        let q = quantile(p, k, df).unwrap();
        let back = cdf(q, k, df).unwrap();
        prop_assert!((back - p).abs() <= 1e-12, "p={} k={} df={} q={} back={}", p, k, df, q, back);
    }

}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn cdf_is_a_probability_and_never_panics(
        q in proptest::num::f64::ANY,
        k in 0u32..120,
        df in proptest::num::f64::ANY,
    ) {
        match cdf(q, k, df) {
            Ok(c) => prop_assert!((0.0..=1.0).contains(&c)),
            Err(_) => prop_assert!(k < 2 || df.is_nan() || df < 1.0 || q.is_nan()),
        }
    }
}

#[test]
fn cdf_is_monotone_in_q_and_deterministic() {
    for &(k, df) in &[(3, 2.0), (10, 7.5), (50, 1000.0), (5, f64::INFINITY)] {
        let dist = StudentizedRange::new(k, df).unwrap();
        let mut prev = 0.0;
        for i in 1..80 {
            let q = 0.1 * f64::from(i);
            let c = dist.cdf(q).unwrap();
            assert!(c >= prev - 1e-15, "k={k} df={df} q={q}");
            if i % 20 == 0 {
                // A freshly built distribution gives the same bits.
                assert_eq!(c.to_bits(), cdf(q, k, df).unwrap().to_bits());
            }
            prev = c;
        }
    }
}

#[test]
fn large_df_approaches_the_normal_limit() {
    for &k in &[3, 10, 50] {
        for &q in &[2.0, 4.0, 6.0] {
            let inf = cdf(q, k, f64::INFINITY).unwrap();
            let big = cdf(q, k, 1e7).unwrap();
            assert!((inf - big).abs() < 1e-6, "k={k} q={q}: {inf} vs {big}");
        }
    }
}
