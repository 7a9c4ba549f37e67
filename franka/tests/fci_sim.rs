//! The FCI backend against PyPI's franka-sim (MuJoCo, speaking FCI v10 as an FR3 does) on
//! 127.0.0.1: connect, read the state, home slowly, a short episode of targets tracked by
//! the 1 kHz loop, and the limits enforced before anything reaches the robot. Where the
//! simulator's venv is not installed (`scripts/franka-sim-venv.sh`) these tests are compiled
//! as ignored (`franka/build.rs`), so they are reported skipped, never passed.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::disallowed_methods)] // fixtures

use std::time::Duration;

use rb2_franka::fake::fci_sim::{FciSim, python};
use rb2_franka::{BackendError, FciBackend, FciConfig};
use rb2_protocol::task::Task;
use rb2_robot::backend::RobotBackend;
use rb2_robot::franka::{DOF, HOME};

fn sim() -> FciSim {
    let python = python().expect("franka/build.rs found the simulator's Python");
    FciSim::start(&python, false).expect("franka-sim starts")
}

fn connect(sim: &FciSim) -> FciBackend {
    let mut cfg = FciConfig::new(sim.address.clone());
    // The simulator runs on an ordinary kernel.
    cfg.realtime = false;
    FciBackend::connect(cfg).unwrap_or_else(|e| panic!("{e}\n{}", sim.log()))
}

fn off(a: &[f64; DOF], b: &[f64; DOF]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
#[cfg_attr(
    rb2_no_franka_sim,
    ignore = "franka-sim is not installed (scripts/franka-sim-venv.sh)"
)]
fn an_episode_over_fci_homes_and_tracks_targets_in_the_simulator() {
    let sim = sim();
    let mut robot = connect(&sim);
    assert_eq!(robot.version(), franka::FciVersion::V10);
    let start = robot.joint_state().expect("a state before any motion");
    assert!(start.positions.iter().all(|q| q.is_finite()));

    let instance = Task::Pouring.protocol().test_set(0).remove(0);
    robot
        .reset(&instance, 0)
        .unwrap_or_else(|e| panic!("{e}\n{}", sim.log()));
    let q = robot.joint_state().unwrap().positions;
    assert!(off(&q, &HOME) <= 0.01, "{q:?}");

    // Thirty periods at 30 Hz, joint 1 sweeping 0.1 rad: the arm follows.
    let mut target = HOME;
    for _ in 0..30 {
        target[0] += 0.1 / 30.0;
        robot
            .apply(&target)
            .unwrap_or_else(|e| panic!("{e}\n{}", sim.log()));
    }
    std::thread::sleep(Duration::from_millis(500));
    let q = robot.joint_state().unwrap().positions;
    assert!(off(&q, &target) < 0.02, "{q:?} vs {target:?}");
}

#[test]
#[cfg_attr(
    rb2_no_franka_sim,
    ignore = "franka-sim is not installed (scripts/franka-sim-venv.sh)"
)]
fn limits_are_enforced_before_the_robot_sees_a_target() {
    let sim = sim();
    let mut robot = connect(&sim);
    let instance = Task::Pouring.protocol().test_set(0).remove(0);
    robot
        .reset(&instance, 0)
        .unwrap_or_else(|e| panic!("{e}\n{}", sim.log()));
    let held = robot.joint_state().unwrap().positions;
    // Beyond the FR3's joint 6 range; then a jump of 0.3 rad in one period.
    for (joint, value, words) in [(5, 0.3, "outside"), (0, HOME[0] + 0.3, "moves")] {
        let mut bad = HOME;
        bad[joint] = value;
        let err = robot.apply(&bad).unwrap_err().to_string();
        assert!(err.contains(words), "{err}");
        let again = robot.apply(&HOME).unwrap_err().to_string();
        assert!(again.contains("stopped"), "{again}");
        std::thread::sleep(Duration::from_millis(300));
        let q = robot.joint_state().unwrap().positions;
        assert!(off(&q, &held) < 0.01, "the robot moved: {q:?}");
        robot.reset(&instance, 0).expect("reset clears the stop");
    }
    drop(robot);
    // A closed backend leaves the simulator reachable for the next client.
    let again = connect(&sim);
    assert!(again.fresh_state().is_ok());
}

#[test]
#[cfg_attr(
    rb2_no_franka_sim,
    ignore = "franka-sim is not installed (scripts/franka-sim-venv.sh)"
)]
fn a_robot_of_another_fci_version_is_refused_by_name() {
    // The simulator speaks FCI v10 only (an FR3); asking for a Panda's v5 must fail clearly.
    let sim = sim();
    let mut cfg = FciConfig::new(sim.address.clone());
    cfg.realtime = false;
    cfg.version = Some(franka::FciVersion::V5);
    let err = FciBackend::connect(cfg)
        .err()
        .expect("a version mismatch")
        .to_string();
    assert!(
        err.contains("cannot connect") && err.contains("server version: 10, library version: 5"),
        "{err}"
    );
}

#[test]
fn no_robot_is_a_clear_error() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let mut cfg = FciConfig::new(format!("127.0.0.1:{port}"));
    cfg.realtime = false;
    let err = FciBackend::connect(cfg).err().expect("nothing listens");
    assert!(
        matches!(err, BackendError::Fci { what, .. } if what.contains("cannot connect")),
        "{err}"
    );
}
