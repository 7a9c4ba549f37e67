//! Both TorchScript paths: modules scripted by Python torch (the committed script run with
//! the workspace's .venv) and a module traced from tch; the I/O contract and its refusals.

use std::path::PathBuf;

use rb2_baselines::{
    BaselineError, DeviceChoice, TorchScriptPolicy, parse_policy, torchscript_identity,
};
use rb2_protocol::task::{Split, Task};
use rb2_robot::campaign::evaluate_policy;
use rb2_robot::franka;
use rb2_robot::policy::{EpisodeContext, Policy};
use rb2_robot::profile::LabProfile;
use tch::{CModule, Kind, Tensor};

use crate::common::{H, W, cached, env, observation, python};

fn scripted() -> PathBuf {
    let py = python();
    cached("torchscript-v1", |dir| {
        let script =
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/scripts/make_torchscript.py");
        let ok = std::process::Command::new(&py)
            .arg(&script)
            .arg(dir)
            .status()
            .unwrap();
        assert!(ok.success(), "{script:?} failed");
    })
}

fn ctx_for<'a>(inst: &'a rb2_protocol::task::TaskInstance) -> EpisodeContext<'a> {
    EpisodeContext {
        instance: inst,
        seed: 0,
        horizon: 10,
        control_hz: 30,
        start_joints: franka::HOME,
        privileged: None,
    }
}

#[test]
fn python_scripted_modules_follow_the_contract() {
    let dir = scripted();
    let probe = (i64::from(H), i64::from(W));
    let inst = Task::Zipping.protocol().instances(Split::Test, 0)[0].clone();

    let mut closed =
        TorchScriptPolicy::load_probed(&dir.join("closed.pt"), DeviceChoice::Cpu, probe).unwrap();
    assert!(!closed.is_open_loop() && closed.is_recurrent());
    closed.reset(&ctx_for(&inst)).unwrap();
    let a1 = closed.act(&observation(0, 0)).unwrap().joint_targets;
    let a2 = closed.act(&observation(1, 0)).unwrap().joint_targets;
    // joints + 0.01 · calls since reset (the module's definition), inside the joint limits.
    assert!((a1[0] - (franka::HOME[0] + 0.01)).abs() < 1e-6, "{a1:?}");
    assert!((a2[0] - (franka::HOME[0] + 0.02)).abs() < 1e-6, "{a2:?}");
    closed.reset(&ctx_for(&inst)).unwrap();
    let a3 = closed.act(&observation(0, 0)).unwrap().joint_targets;
    assert!(
        (a3[0] - a1[0]).abs() < 1e-9,
        "reset() restarts the recurrent state"
    );

    let mut open =
        TorchScriptPolicy::load_probed(&dir.join("open.pt"), DeviceChoice::Cpu, probe).unwrap();
    assert!(open.is_open_loop() && !open.is_recurrent());
    open.reset(&ctx_for(&inst)).unwrap();
    // Plan from the first frame (mean 51/255 = 0.2): row t = joints + 0.001 (t + 1) + 0.2.
    let first = open.act(&observation(0, 51)).unwrap().joint_targets;
    let later = open.act(&observation(3, 255)).unwrap().joint_targets;
    let past = open.act(&observation(9, 0)).unwrap().joint_targets;
    assert!(
        (first[1] - (franka::HOME[1] + 0.001 + 0.2)).abs() < 1e-5,
        "{first:?}"
    );
    assert!(
        (later[1] - (franka::HOME[1] + 0.004 + 0.2)).abs() < 1e-5,
        "played, not re-planned"
    );
    assert!(
        (past[1] - (franka::HOME[1] + 0.005 + 0.2)).abs() < 1e-5,
        "holds the last target"
    );

    // It runs through the evaluation loop like any policy.
    let r = evaluate_policy(
        Task::Zipping,
        &LabProfile::lab_a(),
        &mut closed,
        0,
        ("ts", "1"),
        "ci",
        Some(1),
        env(Some(5)),
        &mut |_, _, _| {},
    )
    .unwrap();
    assert_eq!(r.trials.len(), 1);
    let id = torchscript_identity(&dir.join("closed.pt")).unwrap();
    assert_ne!(
        id.code_hash,
        torchscript_identity(&dir.join("open.pt"))
            .unwrap()
            .code_hash
    );

    // Every --policy form.
    let spec = format!("torchscript:{}", dir.join("closed.pt").display());
    // The results file names the module's own bytes as its code and weights.
    assert_eq!(r.method.identity(), id);
    assert_eq!(id.code_hash, id.weights_hash);
    let loaded = parse_policy(&spec, Task::Zipping, DeviceChoice::Cpu, (H, W)).unwrap();
    assert_eq!(loaded.identity(), id);
    let expert = parse_policy("expert", Task::Zipping, DeviceChoice::Cpu, (H, W)).unwrap();
    assert!(expert.privileged());
    assert_ne!(expert.identity().code_hash, id.code_hash);
    assert!(matches!(
        parse_policy("bc", Task::Zipping, DeviceChoice::Cpu, (H, W)).err(),
        Some(BaselineError::Config(_))
    ));

    for bad in ["bad_arity.pt", "bad_shape.pt"] {
        let e = TorchScriptPolicy::load_probed(&dir.join(bad), DeviceChoice::Cpu, probe).err();
        assert!(
            matches!(e, Some(BaselineError::TorchScriptSignature { .. })),
            "{bad}: {e:?}"
        );
    }
    let junk = dir.join("READY");
    assert!(matches!(
        TorchScriptPolicy::load(&junk, DeviceChoice::Cpu).err(),
        Some(BaselineError::TorchScriptSignature { .. })
    ));
}

#[test]
fn a_module_traced_from_tch_runs_and_a_wrong_one_is_refused() {
    let dir = std::env::temp_dir().join(format!("rb2-ts-tch-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let img = Tensor::zeros(
        [1, 3, i64::from(H), i64::from(W)],
        (Kind::Float, tch::Device::Cpu),
    );
    let q = Tensor::zeros([1, 7], (Kind::Float, tch::Device::Cpu));
    let good = CModule::create_by_tracing(
        "policy",
        "forward",
        &[img.shallow_clone(), q.shallow_clone()],
        &mut |xs| vec![&xs[1] * 0.5 + xs[0].mean(Kind::Float)],
    )
    .unwrap();
    good.save(dir.join("good.pt")).unwrap();
    let wrong = CModule::create_by_tracing("policy", "forward", &[img, q], &mut |xs| {
        vec![xs[1].narrow(1, 0, 3)]
    })
    .unwrap();
    wrong.save(dir.join("wrong.pt")).unwrap();

    let probe = (i64::from(H), i64::from(W));
    let mut p =
        TorchScriptPolicy::load_probed(&dir.join("good.pt"), DeviceChoice::Cpu, probe).unwrap();
    let inst = Task::Zipping.protocol().instances(Split::Test, 0)[0].clone();
    p.reset(&ctx_for(&inst)).unwrap();
    let a = p.act(&observation(0, 0)).unwrap().joint_targets;
    let want = franka::clamp_to_limits(&franka::HOME.map(|v| v * 0.5));
    for j in 0..7 {
        assert!((a[j] - want[j]).abs() < 1e-6, "{a:?} vs {want:?}");
    }
    assert!(matches!(
        TorchScriptPolicy::load_probed(&dir.join("wrong.pt"), DeviceChoice::Cpu, probe).err(),
        Some(BaselineError::TorchScriptSignature { .. })
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}
