//! `rb2 demo --quick`: the README's main job at CI size. Three labs train the baselines on
//! their own simulated demos, run their campaigns, and sign; the new method goes pending →
//! verified because the other two labs re-ran it; every node's digest agrees and an offline
//! reproduction of the export gives it too.
#![cfg(feature = "torch")]
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on a broken fixture

mod common;
use common::{journal_lines, ok, s};

#[test]
fn the_quick_demo_verifies_the_new_method_from_real_reruns_and_every_board_agrees() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("demo");
    let out = ok(&["demo", "--quick", "--dir", s(&dir)]);

    // The new method is pending after its proposer's runs, verified after two re-runs.
    assert!(
        out.contains("lab1 proposed BC-Open/cpu: pending on the board"),
        "{out}"
    );
    assert!(
        out.contains("after 2 re-runs, BC-Open/cpu is verified"),
        "{out}"
    );
    // Three nodes, one digest, and the offline reproduction matches it.
    let digests: Vec<&str> = out
        .lines()
        .filter_map(|l| l.trim().strip_prefix("lab"))
        .filter_map(|l| l.split("board digest ").nth(1))
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    assert_eq!(digests.len(), 3, "{out}");
    assert!(digests.iter().all(|d| *d == digests[0] && d.len() == 64));
    let reproduced = out
        .lines()
        .find_map(|l| l.split("gives the same digest: ").nth(1))
        .expect("an offline reproduction line");
    assert_eq!(reproduced.trim(), digests[0]);
    // The board says its protocol is reduced.
    assert!(out.contains("REDUCED test set of 4"), "{out}");

    // Every number came from episodes: each lab's campaign journaled 6 methods × 4 test
    // instances on each task, and the trained checkpoints are on disk.
    for lab in ["lab1", "lab2", "lab3"] {
        for task in ["pouring", "zipping"] {
            let journal = dir
                .join(lab)
                .join("campaigns")
                .join(format!("{lab}-{task}.json.journal"));
            assert_eq!(journal_lines(&journal), 24, "{}", journal.display());
            let root = dir.join(lab).join("baselines").join(task);
            for m in [
                "bc-open",
                "ndp",
                "bc-closed",
                "bc-lstm",
                "morel",
                "cpu/bc-open",
            ] {
                assert!(root.join(m).join("LATEST").is_file(), "{lab} {task} {m}");
            }
        }
    }
}
