//! The normal-prior Plackett-Luce fit (R PlackettLuce's `normal = list(mu, Sigma)`) beyond
//! the R fixture (`pl_fixtures.rs` checks the fruit example's prior fit against R): a prior
//! so tight that the estimates are its mean, networks the plain fit refuses, order
//! independence, and every kind of bad prior refused with its own error.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic

use rb2_ranker::plackett_luce::{
    NamedValues, NormalPrior, PlError, PlInput, PlOptions, PriorError, Rankings, SigmaRows, fit,
    fit_normal_prior,
};

fn items(names: &[&str]) -> Vec<String> {
    names.iter().map(|s| s.to_string()).collect()
}

/// The fruit example of `?PlackettLuce` (the fixture's rankings), items listed in `order`.
fn fruit(order: &[&str]) -> Rankings {
    let r = |groups: &[&[&str]]| -> Vec<Vec<String>> {
        groups
            .iter()
            .map(|g| g.iter().map(|s| s.to_string()).collect())
            .collect()
    };
    let input = PlInput {
        items: items(order),
        rankings: vec![
            r(&[&["apple"], &["banana"]]),
            r(&[&["banana"], &["orange"], &["pear"], &["apple"]]),
            r(&[&["banana", "orange", "pear"], &["apple"]]),
            r(&[&["apple"], &["banana"], &["orange"]]),
            r(&[&["banana", "orange"], &["apple"]]),
            r(&[&["apple"], &["pear"], &["orange"]]),
        ],
        weights: None,
    };
    Rankings::from_input(&input).unwrap()
}

const FRUIT: [&str; 4] = ["apple", "banana", "orange", "pear"];

fn prior_json(v: serde_json::Value) -> NormalPrior {
    serde_json::from_value(v).unwrap()
}

fn prior_err(set: &Rankings, p: &NormalPrior) -> PriorError {
    match fit_normal_prior(set, &PlOptions::default(), p) {
        Err(PlError::Prior(e)) => e,
        other => panic!("expected a prior error, got {other:?}"),
    }
}

#[test]
fn a_very_tight_prior_pins_the_estimates_to_its_mean() {
    let set = fruit(&FRUIT);
    let mu = [0.3, -0.2, 1.0, 0.05];
    let p = NormalPrior {
        mu: NamedValues(FRUIT.iter().map(|s| s.to_string()).zip(mu).collect()),
        sigma: NormalPrior::iid(&items(&FRUIT), 0.0, 1e-10).sigma,
    };
    let f = fit_normal_prior(&set, &PlOptions::default(), &p).unwrap();
    for (k, name) in FRUIT.iter().enumerate() {
        let raw = f.log_worth_raw.get(name).unwrap();
        assert!((raw - mu[k]).abs() < 1e-6, "{name}: {raw} vs {}", mu[k]);
        let rf = f.fit.log_worth_ref_first.get(name).unwrap();
        assert!((rf - (mu[k] - mu[0])).abs() < 1e-6, "{name}: {rf}");
        // The posterior SEs shrink to the prior's (1e-5 on each log-worth).
        let se = f
            .fit
            .log_worth_ref_first_se
            .as_ref()
            .unwrap()
            .get(name)
            .unwrap();
        assert!(se < 1e-4, "{name}: se {se}");
    }
    // The tie parameters have no prior: they are still estimated from the data.
    let tie2 = f.fit.log_delta.get("tie2").unwrap();
    assert!(tie2.is_finite(), "{tie2}");
    // The log posterior is the data log-likelihood at mu (the prior term is ~0 there).
    assert!((f.logposterior - f.fit.loglik).abs() < 1e-6);
}

#[test]
fn a_vague_prior_approaches_the_maximum_likelihood_fit() {
    let set = fruit(&FRUIT);
    let mle = fit(&set, &PlOptions::default()).unwrap();
    let p = NormalPrior::iid(&items(&FRUIT), 0.0, 1e8);
    let f = fit_normal_prior(&set, &PlOptions::default(), &p).unwrap();
    for name in FRUIT {
        let (a, b) = (
            f.fit.log_worth_ref_first.get(name).unwrap(),
            mle.log_worth_ref_first.get(name).unwrap(),
        );
        assert!((a - b).abs() < 1e-6, "{name}: {a} vs {b}");
    }
    assert!((f.fit.loglik - mle.loglik).abs() < 1e-9);
    // The prior centres the raw log-worths on its mean (0): they sum to 0.
    let sum: f64 = f.log_worth_raw.values().sum();
    assert!(sum.abs() < 1e-6, "{sum}");
}

#[test]
fn a_prior_fits_a_network_the_plain_fit_refuses() {
    // "orange" never wins: no finite MLE, but a finite posterior mode.
    let input = PlInput {
        items: items(&["apple", "banana", "orange"]),
        rankings: vec![
            vec![vec!["apple".into()], vec!["orange".into()]],
            vec![vec!["banana".into()], vec!["apple".into()]],
            vec![vec!["apple".into()], vec!["banana".into()]],
            vec![vec!["banana".into()], vec!["orange".into()]],
        ],
        weights: None,
    };
    let set = Rankings::from_input(&input).unwrap();
    assert!(matches!(
        fit(&set, &PlOptions::default()),
        Err(PlError::NotStronglyConnected { .. })
    ));
    let p = NormalPrior::iid(set.items(), 0.0, 4.0);
    let f = fit_normal_prior(&set, &PlOptions::default(), &p).unwrap();
    let o = f.log_worth_raw.get("orange").unwrap();
    assert!(o.is_finite() && o < f.log_worth_raw.get("apple").unwrap());
    assert_eq!(
        f.fit.order_by_worth.last().map(String::as_str),
        Some("orange")
    );
}

#[test]
fn the_fit_is_the_same_bits_whatever_order_the_items_are_listed_in() {
    let sigma = serde_json::json!({
        "apple": {"apple": 2.0, "banana": 0.5},
        "banana": {"banana": 1.5, "orange": -0.3},
        "orange": {"orange": 3.0},
        "pear": {"pear": 1.0, "apple": 0.2},
    });
    let mu = serde_json::json!({"apple": 0.1, "banana": 0.0, "orange": -0.4, "pear": 0.2});
    let p = prior_json(serde_json::json!({"mu": mu, "Sigma": sigma}));
    let a = fit_normal_prior(&fruit(&FRUIT), &PlOptions::default(), &p).unwrap();
    let b = fit_normal_prior(
        &fruit(&["pear", "orange", "apple", "banana"]),
        &PlOptions::default(),
        &p,
    )
    .unwrap();
    for name in FRUIT {
        let (x, y) = (
            a.log_worth_raw.get(name).unwrap(),
            b.log_worth_raw.get(name).unwrap(),
        );
        assert_eq!(x.to_bits(), y.to_bits(), "{name}");
    }
    assert_eq!(a.logposterior.to_bits(), b.logposterior.to_bits());
}

#[test]
fn the_json_form_is_keyed_by_item_with_omitted_off_diagonals_zero() {
    let p = prior_json(serde_json::json!({
        "mu": {"apple": 0, "banana": 0, "orange": 0, "pear": 0},
        "Sigma": {"apple": {"apple": 9}, "banana": {"banana": 9},
                  "orange": {"orange": 9}, "pear": {"pear": 9}},
    }));
    let q = NormalPrior::iid(&items(&FRUIT), 0.0, 9.0);
    let set = fruit(&FRUIT);
    let (a, b) = (
        fit_normal_prior(&set, &PlOptions::default(), &p).unwrap(),
        fit_normal_prior(&set, &PlOptions::default(), &q).unwrap(),
    );
    assert_eq!(a, b);
    // It round-trips through its JSON form.
    let back: NormalPrior = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
    assert_eq!(back, p);
}

#[test]
fn bad_priors_are_refused_with_what_is_wrong() {
    let set = fruit(&FRUIT);
    let iid = || NormalPrior::iid(&items(&FRUIT), 0.0, 1.0);
    let row = |name: &str, cols: &[(&str, f64)]| {
        (
            name.to_string(),
            NamedValues(cols.iter().map(|(c, v)| (c.to_string(), *v)).collect()),
        )
    };

    // Wrong dimension: mu lacks an item; Sigma lacks a row (its diagonal entry).
    let mut p = iid();
    p.mu.0.pop();
    let e = prior_err(&set, &p);
    assert!(
        matches!(&e, PriorError::Dimension { what: "mu", got: 3, want: 4, missing } if missing == "pear"),
        "{e:?}"
    );
    let mut p = iid();
    p.sigma.0.remove(1);
    let e = prior_err(&set, &p);
    assert!(
        matches!(&e, PriorError::Dimension { got: 3, want: 4, missing, .. } if missing == "banana"),
        "{e:?}"
    );
    assert!(e.to_string().contains("banana"), "{e}");

    // Unknown items, in mu and in Sigma (row and column).
    let mut p = iid();
    p.mu.0.push(("kiwi".into(), 0.0));
    let e = prior_err(&set, &p);
    assert!(
        matches!(&e, PriorError::UnknownItem { what: "mu", item } if item == "kiwi"),
        "{e:?}"
    );
    let mut p = iid();
    p.sigma.0.push(row("kiwi", &[("kiwi", 1.0)]));
    assert!(matches!(prior_err(&set, &p), PriorError::UnknownItem { item, .. } if item == "kiwi"));
    let mut p = iid();
    p.sigma.0[0].1.0.push(("kiwi".into(), 0.1));
    assert!(matches!(prior_err(&set, &p), PriorError::UnknownItem { item, .. } if item == "kiwi"));

    // Duplicates.
    let mut p = iid();
    p.mu.0.push(("apple".into(), 1.0));
    assert!(matches!(prior_err(&set, &p), PriorError::Duplicate { item, .. } if item == "apple"));

    // Not symmetric: both triangles given, and they disagree.
    let mut p = iid();
    p.sigma.0[0].1.0.push(("banana".into(), 0.3));
    p.sigma.0[1].1.0.push(("apple".into(), 0.2));
    let e = prior_err(&set, &p);
    assert!(matches!(&e, PriorError::NotSymmetric { .. }), "{e:?}");
    // ... within rounding they agree (and are averaged).
    let mut p = iid();
    p.sigma.0[0].1.0.push(("banana".into(), 0.3));
    p.sigma.0[1].1.0.push(("apple".into(), 0.3 + 1e-15));
    fit_normal_prior(&set, &PlOptions::default(), &p).unwrap();

    // Not positive definite: a correlation above 1, a singular matrix, a negative variance.
    let mut p = iid();
    p.sigma.0[0].1.0.push(("banana".into(), 1.5));
    let e = prior_err(&set, &p);
    assert!(
        matches!(&e, PriorError::NotPositiveDefinite { item } if item == "banana"),
        "{e:?}"
    );
    let mut p = iid();
    p.sigma.0[2].1.0.push(("pear".into(), 1.0));
    assert!(matches!(
        prior_err(&set, &p),
        PriorError::NotPositiveDefinite { .. }
    ));
    let mut p = iid();
    p.sigma.0[3] = row("pear", &[("pear", -1.0)]);
    assert!(matches!(
        prior_err(&set, &p),
        PriorError::NotPositiveDefinite { item } if item == "pear"
    ));

    // Not finite.
    let mut p = iid();
    p.mu.0[1].1 = f64::NAN;
    assert!(matches!(prior_err(&set, &p), PriorError::NonFinite { .. }));
    let mut p = iid();
    p.sigma.0[1].1.0[0].1 = f64::INFINITY;
    assert!(matches!(prior_err(&set, &p), PriorError::NonFinite { .. }));

    // Pseudo-rankings and a prior are two ways of the same thing: not both.
    let opts = PlOptions {
        npseudo: 0.5,
        ..PlOptions::default()
    };
    assert!(matches!(
        fit_normal_prior(&set, &opts, &iid()),
        Err(PlError::Prior(PriorError::WithPseudo(_)))
    ));
    // An empty prior is a dimension error, not a panic.
    let empty = NormalPrior {
        mu: NamedValues::default(),
        sigma: SigmaRows::default(),
    };
    assert!(matches!(
        prior_err(&set, &empty),
        PriorError::Dimension { got: 0, .. }
    ));
}
