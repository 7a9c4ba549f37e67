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

use rb2_ranker::plackett_luce::{
    NamedValues, NormalPrior, PlError, PlFit, PlInput, PlOptions, PriorFit, Rankings, fit_input,
    fit_normal_prior,
};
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

/// The fixture's prior as its settings record it (`mu` a number for every item, `Sigma`
/// "<v> * identity").
fn fixture_prior(set: &Rankings, v: &Value) -> NormalPrior {
    let mu = v["mu"].as_f64().expect("mu: one number for every item");
    let sigma = v["Sigma"].as_str().expect("Sigma: \"<v> * identity\"");
    let var: f64 = sigma
        .strip_suffix(" * identity")
        .expect("Sigma: \"<v> * identity\"")
        .parse()
        .expect("Sigma's variance");
    NormalPrior::iid(set.items(), mu, var)
}

/// A normal-prior fit against R's, at the fixture's `normal_prior_fit` tolerance (1e-6
/// absolute) for the estimates, and the usual ones for likelihoods and standard errors (R's
/// BFGS estimates are within about 2e-8 of the mode, which moves the likelihood by less than
/// 1e-9 relative and the SEs by far less than 1e-5). R's `vcov()` of a prior fit is
/// re-referenced to the first item after inverting (its first row is zero), so the fixture's
/// `vcov_raw` / `log_worth_raw_se` are compared with `vcov_ref_first` /
/// `log_worth_ref_first_se`; its qvcalc `relerrs` are keyed by item number (that vcov has no
/// dimnames in R).
fn compare_prior(case: &str, pf: &PriorFit, want: &Value) -> Vec<String> {
    let fit = &pf.fit;
    let mut c = Check {
        case: case.to_string(),
        errors: Vec::new(),
    };
    let tol = want_tol();
    let est = |c: &mut Check, w: &str, g: f64, x: f64| c.abs(w, g, x, tol);
    for (key, got) in [
        ("log_worth_ref_first", &fit.log_worth_ref_first),
        ("log_worth_centred", &fit.log_worth_centred),
        ("log_worth_raw", &pf.log_worth_raw),
        ("worth", &fit.worth),
        ("log_delta", &fit.log_delta),
    ] {
        c.named(key, got, &want[key], &est);
    }
    for (key, got) in [
        ("loglik", fit.loglik),
        ("logposterior", pf.logposterior),
        ("deviance", fit.deviance),
        ("aic", fit.aic),
    ] {
        c.rel(key, got, want[key].as_f64().unwrap(), 1e-9, 0.0);
    }
    c.rel(
        "null_loglik",
        fit.null_loglik,
        want["null_loglik"].as_f64().unwrap(),
        1e-12,
        0.0,
    );
    let ints: [(&str, f64); 3] = [
        ("rank", fit.rank as f64),
        ("df_null", fit.df_null),
        ("df_residual", fit.df_residual),
    ];
    for (key, g) in ints {
        if g != want[key].as_f64().unwrap() {
            c.errors
                .push(format!("{case}: {key} {g} want {}", want[key]));
        }
    }
    let tie_orders: Vec<usize> = serde_json::from_value(want["tie_orders"].clone()).unwrap();
    if fit.tie_orders != tie_orders {
        c.errors
            .push(format!("{case}: tie_orders {:?}", fit.tie_orders));
    }
    let se = |c: &mut Check, w: &str, g: f64, x: f64| c.rel(w, g, x, 1e-5, 1e-13);
    let se_fields: [(&str, &Option<NamedValues>); 3] = [
        ("log_worth_raw_se", &fit.log_worth_ref_first_se),
        ("worth_se", &fit.worth_se),
        ("log_delta_se", &fit.log_delta_se),
    ];
    for (key, got) in se_fields {
        match got {
            Some(g) => c.named(key, g, &want[key], &se),
            None => c.errors.push(format!("{case}: {key} missing")),
        }
    }
    let v = &want["vcov_raw"];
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
    let q = fit.quasi.as_ref().expect("quasi");
    let wq = &want["quasi"];
    let qrel = |c: &mut Check, w: &str, g: f64, x: f64| c.rel(w, g, x, 1e-4, 0.0);
    c.named("quasiSE", &q.quasi_se, &wq["quasiSE"], &qrel);
    c.named("quasiVar", &q.quasi_var, &wq["quasiVar"], &qrel);
    // R's keys are item numbers (1-based, in `items` order).
    let by_number = NamedValues(
        wq["relerrs"]
            .as_object()
            .unwrap()
            .iter()
            .map(|(k, x)| {
                let (a, b) = k.split_once(',').unwrap();
                let name = |s: &str| fit.items[s.parse::<usize>().unwrap() - 1].clone();
                (format!("{},{}", name(a), name(b)), x.as_f64().unwrap())
            })
            .collect(),
    );
    let want_relerrs = serde_json::to_value(&by_number).unwrap();
    let rabs = |c: &mut Check, w: &str, g: f64, x: f64| c.abs(w, g, x, 1e-4);
    c.named(
        "relerrs",
        q.relerrs.as_ref().expect("relerrs"),
        &want_relerrs,
        &rabs,
    );
    let order: Vec<String> = serde_json::from_value(want["order_by_worth"].clone()).unwrap();
    if fit.order_by_worth != order {
        c.errors
            .push(format!("{case}: order_by_worth {:?}", fit.order_by_worth));
    }
    c.errors
}

/// The fixture's stated tolerance for the normal-prior fit.
fn want_tol() -> f64 {
    load("pl_fruit_example")["tolerance"]["normal_prior_fit"]["abs"]
        .as_f64()
        .unwrap()
}

#[test]
fn every_fixture_fit_matches_r() {
    let mut errors = Vec::new();
    let mut n_fits = 0;
    let mut n_prior = 0;
    for case in CASES {
        let v = load(case);
        let inp = input(&v);
        for want in v["fits"].as_array().unwrap() {
            if !want["settings"]["normal_prior"].is_null() {
                let label = format!("{case}/{}", want["label"].as_str().unwrap());
                let set = Rankings::from_input(&inp).unwrap();
                let prior = fixture_prior(&set, &want["settings"]["normal_prior"]);
                match fit_normal_prior(&set, &PlOptions::default(), &prior) {
                    Ok(fit) => errors.extend(compare_prior(&label, &fit, want)),
                    Err(e) => errors.push(format!("{label}: fit failed: {e}")),
                }
                n_prior += 1;
                continue;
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
    assert_eq!(n_prior, 1, "the fruit example's normal-prior fit");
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
