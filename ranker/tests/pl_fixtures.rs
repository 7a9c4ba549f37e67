//! Every Plackett-Luce fixture case (R PlackettLuce 0.4.5 / qvcalc 1.0.2) at its stated
//! tolerance.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types
)]
// tests and benches may panic on a broken fixture and read their fixture files

// `!(err <= tol)` on purpose: a NaN must fail the check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use rb2_ranker::plackett_luce::{NamedValues, PlError, PlFit, PlInput, PlOptions, fit_input};
use serde_json::Value;

const CASES: &[&str] = &[
    "pl_fruit_example",
    "pl_nascar83",
    "pl_nascar87_pseudo",
    "pl_pudding",
    "pl_beans",
    "pl_preflib_qualities",
    "pl_rb2_pouring",
    "pl_rb2_scooping",
    "pl_rb2_insertion",
    "pl_rb2_all_tasks",
    "pl_syn_20items_500",
    "pl_syn_100items_5000",
];

fn load(name: &str) -> Value {
    let path = format!("{}/tests/fixtures/{name}.json", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(&path).expect("fixture")).expect("json")
}

fn input(v: &Value) -> PlInput {
    serde_json::from_value(v.clone()).expect("fixture input")
}

struct Check {
    case: String,
    errors: Vec<String>,
}

impl Check {
    fn abs(&mut self, what: &str, got: f64, want: f64, tol: f64) {
        if !((got - want).abs() <= tol) {
            self.errors.push(format!(
                "{}: {what}: got {got}, want {want} (abs tol {tol})",
                self.case
            ));
        }
    }
    fn rel(&mut self, what: &str, got: f64, want: f64, tol: f64, floor: f64) {
        if !((got - want).abs() <= tol * want.abs() + floor) {
            self.errors.push(format!(
                "{}: {what}: got {got}, want {want} (rel tol {tol})",
                self.case
            ));
        }
    }
    fn named(
        &mut self,
        what: &str,
        got: &NamedValues,
        want: &Value,
        f: &dyn Fn(&mut Check, &str, f64, f64),
    ) {
        let want = want.as_object().expect("object");
        if got.0.len() != want.len() {
            self.errors.push(format!(
                "{}: {what}: {} entries, want {}",
                self.case,
                got.0.len(),
                want.len()
            ));
        }
        for (k, w) in want {
            match got.get(k) {
                Some(g) => f(
                    self,
                    &format!("{what}[{k}]"),
                    g,
                    w.as_f64().expect("number"),
                ),
                None => self
                    .errors
                    .push(format!("{}: {what}: missing {k}", self.case)),
            }
        }
    }
}

fn compare(case: &str, fit: &PlFit, want: &Value) -> Vec<String> {
    let mut c = Check {
        case: case.to_string(),
        errors: Vec::new(),
    };
    let tie_orders: Vec<usize> = serde_json::from_value(want["tie_orders"].clone()).unwrap();
    if fit.tie_orders != tie_orders {
        c.errors.push(format!(
            "{case}: tie_orders {:?} want {:?}",
            fit.tie_orders, tie_orders
        ));
    }
    let abs6 = |c: &mut Check, w: &str, g: f64, x: f64| c.abs(w, g, x, 1e-6);
    c.named(
        "log_worth_ref_first",
        &fit.log_worth_ref_first,
        &want["log_worth_ref_first"],
        &abs6,
    );
    c.named(
        "log_worth_centred",
        &fit.log_worth_centred,
        &want["log_worth_centred"],
        &abs6,
    );
    c.named("log_delta", &fit.log_delta, &want["log_delta"], &abs6);
    let worth = |c: &mut Check, w: &str, g: f64, x: f64| {
        if !((g - x).abs() <= 1e-6 * x.abs() || (g - x).abs() <= 1e-9) {
            c.errors.push(format!("{}: {w}: got {g}, want {x}", c.case));
        }
    };
    c.named("worth", &fit.worth, &want["worth"], &worth);
    c.rel(
        "loglik",
        fit.loglik,
        want["loglik"].as_f64().unwrap(),
        1e-9,
        0.0,
    );
    c.rel(
        "null_loglik",
        fit.null_loglik,
        want["null_loglik"].as_f64().unwrap(),
        1e-12,
        0.0,
    );
    for key in ["rank", "df_null", "df_residual"] {
        let w = want[key].as_f64().unwrap();
        let g = match key {
            "rank" => fit.rank as f64,
            "df_null" => fit.df_null,
            _ => fit.df_residual,
        };
        if g != w {
            c.errors.push(format!("{case}: {key} {g} want {w}"));
        }
    }
    let se = |c: &mut Check, w: &str, g: f64, x: f64| c.rel(w, g, x, 1e-5, 1e-13);
    let se_fields: [(&str, &Option<NamedValues>); 4] = [
        ("log_worth_ref_first_se", &fit.log_worth_ref_first_se),
        ("log_worth_centred_se", &fit.log_worth_centred_se),
        ("worth_se", &fit.worth_se),
        ("log_delta_se", &fit.log_delta_se),
    ];
    for (key, got) in se_fields {
        match (got, want[key].is_null()) {
            (Some(g), false) => c.named(key, g, &want[key], &se),
            (None, true) => {}
            (g, _) => c
                .errors
                .push(format!("{case}: {key}: got {g:?}, want {}", want[key])),
        }
    }
    if let Some(v) = want.get("vcov_ref_first") {
        let names: Vec<String> = serde_json::from_value(v["names"].clone()).unwrap();
        let got = fit.vcov_ref_first.as_ref().expect("vcov");
        assert_eq!(got.names, names, "{case}: vcov names");
        for (i, row) in v["matrix"].as_array().unwrap().iter().enumerate() {
            for (j, x) in row.as_array().unwrap().iter().enumerate() {
                c.rel(
                    &format!("vcov[{i}][{j}]"),
                    got.matrix[i][j],
                    x.as_f64().unwrap(),
                    1e-5,
                    1e-12,
                );
            }
        }
    }
    match (want.get("quasi"), &fit.quasi) {
        (Some(wq), Some(q)) => {
            let qrel = |c: &mut Check, w: &str, g: f64, x: f64| c.rel(w, g, x, 1e-4, 0.0);
            c.named("quasiSE", &q.quasi_se, &wq["quasiSE"], &qrel);
            c.named("quasiVar", &q.quasi_var, &wq["quasiVar"], &qrel);
            if let (Some(wr), Some(gr)) = (wq.get("relerrs"), &q.relerrs) {
                let rabs = |c: &mut Check, w: &str, g: f64, x: f64| c.abs(w, g, x, 1e-4);
                c.named("relerrs", gr, wr, &rabs);
            }
        }
        (None, None) => {}
        (w, g) => c
            .errors
            .push(format!("{case}: quasi: got {g:?}, want {w:?}")),
    }
    let order: Vec<String> = serde_json::from_value(want["order_by_worth"].clone()).unwrap();
    if fit.order_by_worth != order {
        c.errors.push(format!(
            "{case}: order_by_worth {:?} want {order:?}",
            fit.order_by_worth
        ));
    }
    c.errors
}

#[test]
fn every_fixture_fit_matches_r() {
    let mut errors = Vec::new();
    let mut n_fits = 0;
    for case in CASES {
        let v = load(case);
        let inp = input(&v);
        for want in v["fits"].as_array().unwrap() {
            if !want["settings"]["normal_prior"].is_null() {
                continue; // normal-prior (Bayesian) fit: not implemented
            }
            let npseudo = want["npseudo"].as_f64().unwrap();
            let opts = PlOptions {
                npseudo,
                ..PlOptions::default()
            };
            // Both ranking versions' fits (version 1 is kept for old federations' boards).
            for (version, fit) in [
                ("v2", fit_input as fn(&_, &_) -> _),
                ("v1", rb2_ranker::v1::plackett_luce::fit_input),
            ] {
                let label = format!("{case}/{} ({version})", want["label"].as_str().unwrap());
                match fit(&inp, &opts) {
                    Ok(fit) => errors.extend(compare(&label, &fit, want)),
                    Err(e) => errors.push(format!("{label}: fit failed: {e}")),
                }
                n_fits += 1;
            }
        }
    }
    assert!(n_fits >= 40, "only {n_fits} fits checked");
    assert!(
        errors.is_empty(),
        "{} mismatches:\n{}",
        errors.len(),
        errors.join("\n")
    );
}

#[test]
fn npseudo0_error_cases_are_refused() {
    let mut n = 0;
    for case in CASES {
        let v = load(case);
        if v.get("npseudo0_error").is_none() {
            continue;
        }
        n += 1;
        let err = fit_input(&input(&v), &PlOptions::default()).unwrap_err();
        assert!(
            matches!(err, PlError::NotStronglyConnected { .. }),
            "{case}: {err:?}"
        );
    }
    // nascar87 (four drivers only lose) must be refused too, though its fixture only has the
    // pseudo fit.
    let v = load("pl_nascar87_pseudo");
    let err = fit_input(&input(&v), &PlOptions::default()).unwrap_err();
    assert!(
        matches!(err, PlError::NotStronglyConnected { .. }),
        "{err:?}"
    );
    assert_eq!(n, 4);
}

#[test]
fn fruit_values_spot_check() {
    let v = load("pl_fruit_example");
    let fit = fit_input(&input(&v), &PlOptions::default()).unwrap();
    assert!((fit.loglik - -14.569739289133).abs() < 1e-11);
    assert!((fit.log_delta.get("tie2").unwrap() - -1.861946710098).abs() < 1e-8);
}
