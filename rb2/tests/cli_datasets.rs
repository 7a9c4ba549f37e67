//! Datasets and trials for other tools, checked with those tools: `rb2 dataset export
//! --format lerobot` loaded by the real `lerobot` package (PyPI, in `.venv-lerobot`),
//! frame by frame against the source episodes; `rb2 dataset import` of both that export
//! (the round trip) and of a dataset lerobot itself wrote, trained on by `rb2 train`; and
//! `rb2 export trials --format parquet` read with pandas, row by row against the CSV.
//!
//! The Python side is `lerobot_check.py`. Where `.venv-lerobot` is missing (see
//! `scripts/lerobot-venv.sh`, which `scripts/test` runs) these tests are compiled as ignored
//! (`rb2/build.rs`), so they are reported skipped with the reason.

#![cfg(feature = "sim")]
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::Path;
use std::process::Command;

use common::{ok, rb2, s};
use rb2_robot::episode::{DatasetWriter, Episode, read_dataset_index};

/// Runs `lerobot_check.py args` offline in `.venv-lerobot`, with its caches under `home`;
/// its stdout, which must be JSON.
#[cfg(not(rb2_no_lerobot))]
fn python(home: &Path, args: &[&str]) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/lerobot_check.py");
    let out = Command::new(env!("RB2_LEROBOT_PYTHON"))
        .arg(script)
        .args(args)
        .env("HF_HUB_OFFLINE", "1")
        .env("HF_DATASETS_OFFLINE", "1")
        .env("HF_HOME", home)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "lerobot_check.py {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or(serde_json::Value::Null)
}

#[cfg(rb2_no_lerobot)]
fn python(_: &Path, _: &[&str]) -> serde_json::Value {
    unreachable!("compiled as ignored")
}

fn episodes(dir: &Path) -> Vec<Episode> {
    let (_, metas) = read_dataset_index(dir).unwrap();
    metas
        .iter()
        .map(|m| Episode::read(&DatasetWriter::episode_path(dir, m.episode_index)).unwrap())
        .collect()
}

fn f32_round(rows: &[[f64; 7]]) -> Vec<[f64; 7]> {
    rows.iter()
        .map(|r| r.map(|x| f64::from(x as f32)))
        .collect()
}

#[cfg_attr(
    rb2_no_lerobot,
    ignore = "no .venv-lerobot with lerobot 0.4.4 (scripts/lerobot-venv.sh, run by scripts/test, installs it; or set RB2_LEROBOT_PYTHON)"
)]
#[test]
fn lerobot_loads_an_export_frame_for_frame_and_it_imports_back() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("src");
    ok(&[
        "collect",
        "--task",
        "zipping",
        "--limit",
        "2",
        "--width",
        "16",
        "--height",
        "12",
        "--out",
        s(&src),
    ]);
    let root = dir.path().join("lerobot");
    let v: serde_json::Value = serde_json::from_str(&ok(&[
        "--json",
        "dataset",
        "export",
        "--format",
        "lerobot",
        "--data",
        s(&src),
        "--out",
        s(&root),
    ]))
    .unwrap();
    assert_eq!(v["episodes"], 2);
    // lerobot itself iterates every frame and compares it with the .rb2ep files, which it
    // decodes on its own (state, action, pixels, indices, timestamp, task, stats).
    let checked = python(dir.path(), &["check-export", s(&src), s(&root)]);
    assert_eq!(checked["episodes"], 2);
    assert_eq!(checked["frames"], v["frames"]);
    assert_eq!(checked["frames"], 600, "two episodes of 299 actions");

    // Exporting over a dataset is refused.
    let again = rb2(&[
        "dataset",
        "export",
        "--format",
        "lerobot",
        "--data",
        s(&src),
        "--out",
        s(&root),
    ]);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("not empty"));

    // The round trip: the same episodes, metadata and frames bit for bit, states and actions
    // rounded to f32 (LeRobot's dtype).
    let back = dir.path().join("back");
    ok(&[
        "dataset",
        "import",
        "--format",
        "lerobot",
        "--from",
        s(&root),
        "--out",
        s(&back),
    ]);
    assert_eq!(
        std::fs::read(src.join("meta/info.json")).unwrap(),
        std::fs::read(back.join("meta/info.json")).unwrap()
    );
    let (a, b) = (episodes(&src), episodes(&back));
    assert_eq!(a.len(), b.len());
    for (a, b) in a.iter().zip(&b) {
        assert_eq!(a.meta, b.meta);
        assert_eq!((a.width, a.height), (b.width, b.height));
        assert!(a.frames == b.frames, "frames differ");
        assert_eq!(f32_round(&a.joint_pos), b.joint_pos);
        assert_eq!(f32_round(&a.joint_vel), b.joint_vel);
        assert_eq!(f32_round(&a.actions), b.actions);
        assert_ne!(
            a.joint_pos, b.joint_pos,
            "f64 → f32 is lossy for simulated joints"
        );
    }
}

#[cfg_attr(
    rb2_no_lerobot,
    ignore = "no .venv-lerobot with lerobot 0.4.4 (scripts/lerobot-venv.sh, run by scripts/test, installs it; or set RB2_LEROBOT_PYTHON)"
)]
#[test]
fn a_labs_own_lerobot_demos_import_and_train_a_baseline() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("lab-demos");
    let values = dir.path().join("values.json");
    python(dir.path(), &["make-foreign", s(&root), s(&values)]);
    let want: serde_json::Value = serde_json::from_slice(&std::fs::read(&values).unwrap()).unwrap();

    // Not an rb2 export: the task must be named.
    let data = dir.path().join("data");
    let out = rb2(&[
        "dataset",
        "import",
        "--format",
        "lerobot",
        "--from",
        s(&root),
        "--out",
        s(&data),
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--task"));
    ok(&[
        "dataset",
        "import",
        "--format",
        "lerobot",
        "--from",
        s(&root),
        "--out",
        s(&data),
        "--task",
        "zipping",
    ]);
    let eps = episodes(&data);
    let want_eps = want["episodes"].as_array().unwrap();
    assert_eq!(eps.len(), want_eps.len());
    for (ep, frames) in eps.iter().zip(want_eps) {
        let frames = frames.as_array().unwrap();
        assert_eq!(ep.joint_pos.len(), frames.len());
        assert_eq!(
            ep.actions.len(),
            frames.len() - 1,
            "the last frame's action is dropped"
        );
        assert_eq!(ep.meta.policy, "expert");
        assert_eq!(ep.meta.task, rb2_protocol::task::Task::Zipping);
        for (t, f) in frames.iter().enumerate() {
            let num = |v: &serde_json::Value| v.as_f64().unwrap();
            let state: Vec<f64> = f["state"].as_array().unwrap().iter().map(num).collect();
            let got: Vec<f64> = ep.joint_pos[t]
                .iter()
                .chain(&ep.joint_vel[t])
                .copied()
                .collect();
            assert_eq!(got, state, "state of frame {t}");
            if let Some(a) = ep.actions.get(t) {
                let action: Vec<f64> = f["action"].as_array().unwrap().iter().map(num).collect();
                assert_eq!(a.to_vec(), action, "action of frame {t}");
            }
            let px: Vec<u8> = f["image"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_u64().unwrap() as u8)
                .collect();
            assert!(ep.frame(t).unwrap() == px.as_slice(), "pixels of frame {t}");
        }
    }

    // The imported demos are what `rb2 train --data` takes.
    let ckpt = dir.path().join("ckpt");
    let v: serde_json::Value = serde_json::from_str(&ok(&[
        "--json",
        "train",
        "--method",
        "bc-closed",
        "--task",
        "zipping",
        "--data",
        s(&data),
        "--out",
        s(&ckpt),
        "--preset",
        "tiny",
        "--device",
        "cpu",
    ]))
    .unwrap();
    assert!(v["epochs_run"].as_u64().unwrap() > 0, "{v}");
}

#[cfg_attr(
    rb2_no_lerobot,
    ignore = "no .venv-lerobot with pandas (scripts/lerobot-venv.sh, run by scripts/test, installs it; or set RB2_LEROBOT_PYTHON)"
)]
#[test]
fn the_trials_parquet_is_the_csv_with_types() {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/demo-export.rb2");
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("trials.parquet");
    let said = ok(&[
        "export",
        "trials",
        "--from",
        s(&fixture),
        "--format",
        "parquet",
        "--out",
        s(&file),
    ]);
    let csv_out = rb2(&["export", "trials", "--from", s(&fixture)]);
    assert!(csv_out.status.success());
    let mut reader = csv::Reader::from_reader(csv_out.stdout.as_slice());
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    assert!(said.contains(&format!("{} trials", rows.len())), "{said}");

    let table = python(dir.path(), &["trials", s(&file)]);
    let dtypes = &table["dtypes"];
    let names: Vec<&String> = dtypes.as_object().unwrap().keys().collect();
    let mut sorted_header = header.clone();
    sorted_header.sort();
    assert_eq!(names, sorted_header.iter().collect::<Vec<_>>());
    for (col, ty) in [
        ("object", "int64"),
        ("position", "int64"),
        ("seq", "int64"),
        ("protocol_version", "int64"),
        ("metric", "float64"),
        ("success", "bool"),
    ] {
        assert_eq!(dtypes[col], ty, "{col}");
    }
    let got = table["rows"].as_array().unwrap();
    assert_eq!(got.len(), rows.len());
    assert!(!rows.is_empty());
    for (g, r) in got.iter().zip(&rows) {
        for (name, text) in header.iter().zip(r.iter()) {
            let v = &g[name.as_str()];
            let same = match v {
                serde_json::Value::String(x) => x == text,
                serde_json::Value::Bool(b) => text == if *b { "true" } else { "false" },
                serde_json::Value::Number(n) if n.is_i64() => n.to_string() == text,
                serde_json::Value::Number(n) => n.as_f64() == text.parse::<f64>().ok(),
                _ => false,
            };
            assert!(same, "{name}: parquet {v} vs csv {text:?}");
        }
    }
}
