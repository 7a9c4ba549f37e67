//! A campaign on a (fake) real robot, run by a person at a terminal: `rb2 campaign run` in
//! tmux, driven with keystrokes as an operator would — confirm the placement, run, type a
//! bad metric and then a good one, redo a trial with a reason, skip one with a reason — and
//! afterwards the journal and the operator log hold exactly what was done and why.
#![cfg(feature = "robot")]
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on a broken fixture

use std::process::Command;
use std::time::{Duration, Instant};

use rb2_franka::fake::{FakeFr3, FakeSetup};
use rb2_robot::franka::HOME;
use rb2_robot::ros2::rmw::{IMAGE, JOINT_STATE, JOINT_TRAJECTORY, KeyMapping};

mod common;
use common::{dev_lab, ok, s};

/// The tmux `rb2/build.rs` found (the test is compiled ignored without one).
fn tmux() -> &'static str {
    option_env!("RB2_TMUX").unwrap_or("tmux")
}

struct Tmux(String);

impl Tmux {
    fn start(name: String, command: &str) -> Tmux {
        let status = Command::new(tmux())
            .args([
                "new-session",
                "-d",
                "-s",
                &name,
                "-x",
                "200",
                "-y",
                "50",
                command,
            ])
            .status()
            .unwrap();
        assert!(status.success());
        Tmux(name)
    }

    /// The whole pane, its scrollback included.
    fn screen(&self) -> String {
        let out = Command::new(tmux())
            .args(["capture-pane", "-p", "-J", "-S", "-1000", "-t", &self.0])
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    /// Waits until `text` appears `times` times on the screen.
    fn wait_for(&self, text: &str, times: usize) {
        let until = Instant::now() + Duration::from_secs(120);
        loop {
            let screen = self.screen();
            if screen.matches(text).count() >= times {
                return;
            }
            assert!(
                Instant::now() < until,
                "{text:?} ×{times} never appeared:\n{screen}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Types `keys` and Enter.
    fn answer(&self, keys: &str) {
        let mut args = vec!["send-keys", "-t", &self.0];
        if !keys.is_empty() {
            args.extend(["-l", keys]);
            assert!(Command::new(tmux()).args(&args).status().unwrap().success());
            args.truncate(3);
        }
        args.push("Enter");
        assert!(Command::new(tmux()).args(&args).status().unwrap().success());
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = Command::new(tmux())
            .args(["kill-session", "-t", &self.0])
            .status();
    }
}

#[test]
#[cfg_attr(rb2_no_tmux, ignore = "no tmux (scripts/test installs it)")]
fn an_operator_runs_a_campaign_on_the_robot_from_a_terminal() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let lab = dev_lab(dir);
    let small = ["--width", "16", "--height", "12"];
    let demos = common::zipping_demo(dir);
    let campaign = dir.join("c.json");
    let methods = format!("Replay=replay:{}", demos.display());
    let mut plan = vec!["campaign", "plan", "--dir", s(&lab), "--task", "zipping"];
    plan.extend(["--methods", &methods, "--limit", "2", "--seed", "5"]);
    plan.extend(["--backend", "ros2", "--out", s(&campaign)]);
    plan.extend(small);
    ok(&plan);
    // The scripted expert cannot run on a real robot: refused when planning.
    let other = dir.join("x.json");
    let mut expert = plan.clone();
    expert[7] = "expert";
    if let Some(out) = expert.iter_mut().find(|a| **a == s(&campaign)) {
        *out = s(&other);
    }
    let refused = common::rb2(&expert);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("ground truth"));

    let rmw = KeyMapping::RmwZenoh { domain: 0 };
    let robot = FakeFr3::start(FakeSetup {
        state_key: rmw.publish_key("/joint_states", &JOINT_STATE).unwrap(),
        command_key: rmw
            .publish_key("/fr3_arm_controller/joint_trajectory", &JOINT_TRAJECTORY)
            .unwrap(),
        attach: true,
        start: HOME,
        camera_key: Some(rmw.publish_key("/camera/color/image_raw", &IMAGE).unwrap()),
    })
    .unwrap();
    let command = format!(
        "{} campaign run --dir {} {} --connect {} --camera /camera/color/image_raw \
         --speed-fraction 1; echo RB2-EXIT=$?; sleep 600",
        env!("CARGO_BIN_EXE_rb2"),
        s(&lab),
        s(&campaign),
        robot.endpoint
    );
    let tmux = Tmux::start(format!("rb2-operator-{}", std::process::id()), &command);

    // Trial 1: placed, run; the operator saw it go wrong and redoes it.
    tmux.wait_for("placed, go", 1);
    assert!(tmux.screen().contains("the intended placement: "));
    tmux.answer("");
    tmux.wait_for("the metric · r redo", 1);
    assert!(
        tmux.screen()
            .contains("zipped_fraction: the fraction of the zipper")
    );
    tmux.answer("r");
    tmux.wait_for("reason to redo this trial", 1);
    tmux.answer("the zipper slipped out of the clamp");
    // Placed again, run again; a mistyped metric is refused, then 0.7.
    tmux.wait_for("placed, go", 2);
    tmux.answer("");
    tmux.wait_for("the metric · r redo", 2);
    tmux.answer("1.5");
    tmux.wait_for("not in [0, 1]", 1);
    tmux.answer("0.7");
    tmux.wait_for("journaled: Replay metric 0.7", 1);
    // Trial 2: skipped for later.
    tmux.wait_for("placed, go", 3);
    tmux.answer("s");
    tmux.wait_for("reason to skip this trial", 1);
    tmux.answer("cup missing");
    tmux.wait_for("RB2-EXIT=", 1);
    let screen = tmux.screen();
    assert!(screen.contains("RB2-EXIT=0"), "{screen}");
    assert!(screen.contains("1 of 2 trials done; 1 skipped"), "{screen}");
    // The robot really ran the episodes.
    assert!(robot.received().len() > 100, "{}", robot.received().len());

    let journal = std::fs::read_to_string(dir.join("c.json.journal")).unwrap();
    let lines: Vec<serde_json::Value> = journal
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 1);
    assert_eq!(lines[0]["metric"], 0.7);
    assert_eq!(lines[0]["success"], true);
    let log = std::fs::read_to_string(dir.join("c.json.operator.jsonl")).unwrap();
    let events: Vec<(String, String)> = log
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|e| e["event"] != "failed")
        .map(|e| {
            (
                e["event"].as_str().unwrap().to_string(),
                e["reason"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    assert_eq!(
        events,
        [
            ("redo".into(), "the zipper slipped out of the clamp".into()),
            ("skip".into(), "cup missing".into())
        ]
    );
    let status = ok(&["campaign", "status", "--dir", s(&lab), s(&campaign)]);
    assert!(status.contains("1 of 2 trials done"), "{status}");
}
