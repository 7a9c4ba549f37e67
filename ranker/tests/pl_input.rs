//! The streaming reader of the `{items, rankings, weights}` input (`Rankings: Deserialize`,
//! what `rb2 stats plackett-luce` uses) against the tree route (`PlInput` then
//! `Rankings::from_input`): the same ranking set, the same fit bits and the same typed errors,
//! whatever order the object's keys come in.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types
)] // tests may panic on a broken fixture and read their fixture files

use rb2_ranker::plackett_luce::{PlInput, PlOptions, Rankings, fit};
use serde_json::{Value, json};

fn fixture(name: &str) -> String {
    let path = format!("{}/tests/fixtures/{name}.json", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(path).unwrap()
}

/// The tree route's result, or its error message.
fn tree(text: &str) -> Result<Rankings, String> {
    let input: PlInput = serde_json::from_str(text).map_err(|e| e.to_string())?;
    Rankings::from_input(&input).map_err(|e| e.to_string())
}

fn stream(text: &str) -> Result<Rankings, String> {
    serde_json::from_str::<Rankings>(text).map_err(|e| e.to_string())
}

/// The object with its keys written in the given order.
fn reorder(v: &Value, keys: &[&str]) -> String {
    let mut parts = Vec::new();
    for k in keys {
        if let Some(x) = v.get(*k) {
            parts.push(format!("{}:{}", json!(k), x));
        }
    }
    format!("{{{}}}", parts.join(","))
}

#[test]
fn every_fixture_reads_to_the_same_set_and_fit() {
    for case in [
        "pl_fruit_example",
        "pl_nascar83",
        "pl_pudding",
        "pl_beans",
        "pl_rb2_all_tasks",
        "pl_syn_100items_5000",
    ] {
        let text = fixture(case);
        let want = tree(&text).unwrap();
        assert_eq!(stream(&text).unwrap(), want, "{case}");
        let v: Value = serde_json::from_str(&text).unwrap();
        for keys in [
            ["rankings", "weights", "items"],
            ["weights", "items", "rankings"],
        ] {
            let got = stream(&reorder(&v, &keys)).unwrap();
            assert_eq!(got, want, "{case} {keys:?}");
        }
        let opts = PlOptions {
            npseudo: 0.5,
            ..PlOptions::default()
        };
        assert_eq!(
            fit(&stream(&text).unwrap(), &opts),
            fit(&want, &opts),
            "{case}"
        );
    }
}

#[test]
fn bad_input_gives_the_same_typed_error_in_any_key_order() {
    let cases = [
        // unknown item, repeated item, empty group, weight count, bad weight, duplicate name
        json!({"items": ["a", "b"], "rankings": [[["a"], ["z"]]]}),
        json!({"items": ["a", "b"], "rankings": [[["a"], ["b"]], [["a", "b", "a"]]]}),
        json!({"items": ["a", "b"], "rankings": [[["a"], [], ["b"]]]}),
        json!({"items": ["a", "b"], "rankings": [[["a"], ["b"]]], "weights": [1, 2]}),
        json!({"items": ["a", "b"], "rankings": [[["a"], ["b"]]], "weights": [-1]}),
        json!({"items": ["a", "a"], "rankings": []}),
        json!({"items": [], "rankings": []}),
    ];
    for v in &cases {
        let want = tree(&v.to_string()).unwrap_err();
        for keys in [
            ["items", "rankings", "weights"],
            ["rankings", "weights", "items"],
        ] {
            let got = stream(&reorder(v, &keys)).unwrap_err();
            assert!(got.starts_with(&want), "{v} {keys:?}: {got} vs {want}");
        }
    }
    for bad in [
        r#"{"rankings": []}"#,
        r#"{"items": ["a"]}"#,
        r#"{"items": ["a"], "items": ["a"], "rankings": []}"#,
        r#"{"items": ["a"], "rankings": [[[1]]]}"#,
        r#"[1, 2]"#,
    ] {
        assert!(stream(bad).is_err(), "{bad}");
    }
    // Unknown keys are skipped, whatever they hold.
    let ok = r#"{"fits": [{"x": [1, {"y": null}]}], "items": ["a", "b"], "rankings": [[["b"], ["a"]]], "weights": null}"#;
    assert_eq!(stream(ok).unwrap(), tree(ok).unwrap());
}
