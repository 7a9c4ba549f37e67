//! Every bad input is a typed error: checkpoints of another task, method or shape, truncated
//! or tampered files, a dataset of another task, `--device cuda` without CUDA.

use std::path::Path;

use rb2_baselines::checkpoint::Checkpoint;
use rb2_baselines::{
    BaselineError, DeviceChoice, Method, TrainOptions, load_checkpoint_policy, parse_policy,
    train_with,
};
use rb2_protocol::task::{Split, Task};
use rb2_robot::franka;
use rb2_robot::policy::EpisodeContext;

use crate::common::{out_dir, tiny, zipping_data};

fn opts() -> TrainOptions {
    TrainOptions {
        device: DeviceChoice::Cpu,
        seed: 1,
        ..Default::default()
    }
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

/// Rewrites the manifest entry of `file` so only the deeper checks can object.
fn rehash(dir: &Path, file: &str) {
    let p = dir.join("manifest.json");
    let mut m: serde_json::Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
    let h = blake3::hash(&std::fs::read(dir.join(file)).unwrap())
        .to_hex()
        .to_string();
    m["files"][file] = serde_json::Value::String(h);
    std::fs::write(&p, serde_json::to_vec(&m).unwrap()).unwrap();
}

#[test]
fn bad_checkpoints_datasets_and_devices_are_typed_errors() {
    let data = zipping_data();
    let out = out_dir("errors");
    let mut cfg = tiny();
    cfg.pose.epochs = 1;
    cfg.bc_closed.epochs = 1;
    train_with(
        Method::BcClosed,
        Task::Zipping,
        &data,
        &out,
        cfg.clone(),
        &opts(),
        &mut |_| {},
    )
    .unwrap();
    let ck = Checkpoint::open(&out).unwrap();

    // Another task: refused when loading for it, and when an episode of it starts.
    let spec = format!("ckpt:{}", out.display());
    assert!(matches!(
        parse_policy(&spec, Task::Pouring, DeviceChoice::Cpu, (24, 32)).err(),
        Some(BaselineError::CheckpointTask {
            found: Task::Zipping,
            expected: Task::Pouring,
            ..
        })
    ));
    let mut p = load_checkpoint_policy(&out).unwrap();
    let inst = Task::Pouring.protocol().instances(Split::Test, 0)[0].clone();
    let ctx = EpisodeContext {
        instance: &inst,
        seed: 0,
        horizon: 10,
        control_hz: 30,
        start_joints: franka::HOME,
        privileged: None,
    };
    assert!(p.reset(&ctx).is_err());
    // Another method.
    assert!(matches!(
        ck.expect(None, Some(Method::Ndp)),
        Err(BaselineError::CheckpointMethod {
            found: Method::BcClosed,
            ..
        })
    ));
    let pose_out = out_dir("errors-pose");
    train_with(
        Method::Pose,
        Task::Zipping,
        &data,
        &pose_out,
        cfg.clone(),
        &opts(),
        &mut |_| {},
    )
    .unwrap();
    assert!(matches!(
        load_checkpoint_policy(&pose_out).err(),
        Some(BaselineError::CheckpointMethod {
            found: Method::Pose,
            ..
        })
    ));

    // Another shape: a spec whose head is wider than the weights.
    let shaped = out_dir("errors-shape");
    copy_dir(&ck.dir, &shaped);
    let sp = shaped.join("spec.json");
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(&sp).unwrap()).unwrap();
    v["config"]["bc_hidden"] = serde_json::json!(48);
    std::fs::write(&sp, serde_json::to_vec(&v).unwrap()).unwrap();
    rehash(&shaped, "spec.json");
    let e = Checkpoint::open(&shaped)
        .unwrap()
        .load_model(tch::Device::Cpu)
        .err();
    assert!(
        matches!(e, Some(BaselineError::CheckpointShape { .. })),
        "{e:?}"
    );

    // Truncated weights (manifest re-hashed, so the safetensors check itself must object).
    let cut = out_dir("errors-cut");
    copy_dir(&ck.dir, &cut);
    let w = cut.join("weights.safetensors");
    let bytes = std::fs::read(&w).unwrap();
    std::fs::write(&w, &bytes[..bytes.len() - 100]).unwrap();
    rehash(&cut, "weights.safetensors");
    let e = Checkpoint::open(&cut).err();
    assert!(
        matches!(e, Some(BaselineError::Safetensors { .. })),
        "{e:?}"
    );
    std::fs::write(&w, &bytes[..5]).unwrap();
    assert!(matches!(
        Checkpoint::open(&cut).err(),
        Some(BaselineError::Safetensors { .. })
    ));
    // A tampered file without a new manifest.
    let tampered = out_dir("errors-tamper");
    copy_dir(&ck.dir, &tampered);
    let n = tampered.join("norm.json");
    let mut t = std::fs::read(&n).unwrap();
    t.push(b' ');
    std::fs::write(&n, t).unwrap();
    assert!(matches!(
        Checkpoint::open(&tampered).err(),
        Some(BaselineError::CheckpointCorrupt { .. })
    ));
    // No checkpoint at all.
    assert!(matches!(
        load_checkpoint_policy(&data).err(),
        Some(BaselineError::CheckpointCorrupt { .. })
    ));

    // A dataset of another task.
    let e = train_with(
        Method::BcClosed,
        Task::Pouring,
        &data,
        &out_dir("x"),
        cfg.clone(),
        &opts(),
        &mut |_| {},
    )
    .err();
    assert!(
        matches!(
            e,
            Some(BaselineError::DatasetTask {
                found: Task::Zipping,
                expected: Task::Pouring,
                ..
            })
        ),
        "{e:?}"
    );

    // --device cuda: an error exactly when libtorch sees no CUDA.
    let cuda = TrainOptions {
        device: DeviceChoice::Cuda,
        ..opts()
    };
    let r = train_with(
        Method::Pose,
        Task::Zipping,
        &data,
        &out_dir("cuda"),
        cfg,
        &cuda,
        &mut |_| {},
    );
    if tch::Cuda::is_available() {
        assert!(r.is_ok(), "{:?}", r.err());
    } else {
        assert!(matches!(r.err(), Some(BaselineError::CudaUnavailable)));
    }
    for d in [&out, &pose_out, &shaped, &cut, &tampered] {
        let _ = std::fs::remove_dir_all(d);
    }
}
