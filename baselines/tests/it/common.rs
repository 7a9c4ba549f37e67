//! Shared fixtures: simulator-generated datasets, tiny configs, a synthetic observation.

use std::path::{Path, PathBuf};

use rb2_baselines::TrainConfig;
use rb2_protocol::task::Task;
use rb2_robot::campaign;
use rb2_robot::collect;
use rb2_robot::env::{EnvConfig, Observation};
use rb2_robot::franka;
use rb2_robot::profile::LabProfile;
use rb2_robot::render::Image;

pub const W: u32 = 32;
pub const H: u32 = 24;

pub fn env(horizon: Option<u32>) -> EnvConfig {
    EnvConfig {
        width: W,
        height: H,
        horizon,
    }
}

/// Creates `name` once (shared by the test processes nextest runs in parallel): built in a
/// private directory, then renamed into place; a loser of the race uses the winner's.
pub fn cached(name: &str, build: impl FnOnce(&Path)) -> PathBuf {
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("rb2-baselines-data-v1");
    let dest = root.join(name);
    if dest.join("READY").is_file() {
        return dest;
    }
    std::fs::create_dir_all(&root).unwrap();
    let tmp = root.join(format!(".{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).unwrap();
    build(&tmp);
    std::fs::write(tmp.join("READY"), b"").unwrap();
    if std::fs::rename(&tmp, &dest).is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    assert!(dest.join("READY").is_file(), "{dest:?}");
    dest
}

/// Zipping: 12 expert demos of 20 steps, pose pairs, noisy demos and random interaction.
pub fn zipping_data() -> PathBuf {
    cached("zipping-short", |dir| {
        let p = LabProfile::lab_a();
        campaign::collect(
            Task::Zipping,
            &p,
            &dir.join("demos"),
            0,
            Some(12),
            env(Some(20)),
            &mut |_, _, _| {},
        )
        .unwrap();
        collect::collect_pose_pairs(
            Task::Zipping,
            &p,
            &dir.join(rb2_baselines::data::poses::POSE_FILE),
            48,
            0,
            env(None),
            &mut |_, _| {},
        )
        .unwrap();
        collect::collect_noisy_demos(
            Task::Zipping,
            &p,
            &dir.join("noisy"),
            0,
            Some(6),
            &[0.02, 0.05],
            env(Some(20)),
            &mut |_, _, _| {},
        )
        .unwrap();
        collect::collect_random_interaction(
            Task::Zipping,
            &p,
            &dir.join("random"),
            0,
            6,
            0.02,
            0.3,
            env(Some(20)),
            &mut |_, _, _| {},
        )
        .unwrap();
    })
}

/// A fresh output directory.
pub fn out_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("rb2-out-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

pub fn tiny() -> TrainConfig {
    TrainConfig::tiny()
}

pub fn observation(step: u32, shade: u8) -> Observation {
    Observation {
        image: Image {
            width: W,
            height: H,
            rgb: vec![shade; (W * H * 3) as usize],
        },
        joint_positions: franka::HOME,
        joint_velocities: [0.0; 7],
        step,
    }
}

/// The workspace's python with torch, or a failure naming the setup script.
pub fn python() -> PathBuf {
    let py = Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python");
    let ok = std::process::Command::new(&py)
        .args(["-c", "import torch"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    assert!(
        ok,
        "{} with torch is missing: run scripts/setup.sh (it installs torch==2.11.0 into .venv)",
        py.display()
    );
    py
}
