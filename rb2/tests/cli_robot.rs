//! `rb2 robot check --backend ros2` against a fake FR3 behind a Zenoh router on 127.0.0.1:
//! the check connects, reads the joints, checks the limits, moves slowly home and saves a
//! camera frame, as a lab does on day one; and it fails by step, with the reason, when the
//! robot is not reachable or stands outside the safe range.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::disallowed_methods)] // fixtures

use std::process::Command;
use std::time::Duration;

use rb2_franka::fake::fci_sim::{FciSim, python};
use rb2_franka::fake::{FakeFr3, FakeSetup};
use rb2_robot::franka::{DOF, HOME};
use rb2_robot::ros2::msg::{self, Header, Image};
use rb2_robot::ros2::rmw::{IMAGE, JOINT_STATE, JOINT_TRAJECTORY, KeyMapping};

fn fake(start: [f64; DOF]) -> FakeFr3 {
    let rmw = KeyMapping::RmwZenoh { domain: 0 };
    FakeFr3::start(FakeSetup {
        state_key: rmw.publish_key("/joint_states", &JOINT_STATE).unwrap(),
        command_key: rmw
            .publish_key("/fr3_arm_controller/joint_trajectory", &JOINT_TRAJECTORY)
            .unwrap(),
        attach: true,
        start,
        camera_key: None,
    })
    .unwrap()
}

fn rb2(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rb2"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn day_one_check_homes_the_robot_and_saves_a_camera_frame() {
    let mut start = HOME;
    start[0] -= 0.08;
    let robot = fake(start);
    // A 64×48 bgr8 camera, publishing on rmw_zenoh's key until the check is done.
    let image = Image {
        header: Header::default(),
        height: 48,
        width: 64,
        encoding: "bgr8".into(),
        is_bigendian: 0,
        step: 64 * 3,
        data: (0..48 * 64)
            .flat_map(|i| [10, 20, (i % 256) as u8])
            .collect(),
    };
    let camera_key = KeyMapping::RmwZenoh { domain: 0 }
        .publish_key("/camera/color/image_raw", &IMAGE)
        .unwrap();
    let bytes = msg::encode(&image).unwrap();
    let stop = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|scope| {
        scope.spawn(|| {
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                robot.put(&camera_key, bytes.clone()).unwrap();
                std::thread::sleep(Duration::from_millis(30));
            }
        });
        let dir = tempfile::tempdir().unwrap();
        let png = dir.path().join("frame.png");
        let (ok, out, err) = rb2(&[
            "--json",
            "robot",
            "check",
            "--backend",
            "ros2",
            "--connect",
            &robot.endpoint,
            "--camera",
            "/camera/color/image_raw",
            "--frame",
            png.to_str().unwrap(),
        ]);
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        assert!(ok, "{err}");
        let report: serde_json::Value = serde_json::from_str(&out).unwrap();
        let positions: Vec<f64> =
            serde_json::from_value(report["joints"]["positions"].clone()).unwrap();
        assert_eq!(positions, start.to_vec());
        assert_eq!(report["home"]["moved"], true);
        assert!(report["home"]["max_error_rad"].as_f64().unwrap() <= 0.01);
        // The robot really went home, in many small steps.
        assert!(
            robot
                .joints()
                .iter()
                .zip(&HOME)
                .all(|(a, b)| (a - b).abs() <= 0.01)
        );
        assert!(robot.received().len() >= 4, "{}", robot.received().len());
        assert_eq!(report["camera"]["width"], 64);
        assert_eq!(report["dropped_samples"]["count"], 0);
        // The PNG is the camera's frame, as RGB.
        let decoder =
            png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (64, 48));
        assert_eq!(&buf[..6], &[0, 20, 10, 1, 20, 10]);
    });
}

#[test]
fn read_only_check_sends_nothing_and_failures_name_their_step() {
    let robot = fake(HOME);
    let (ok, out, err) = rb2(&[
        "robot",
        "check",
        "--backend",
        "ros2",
        "--connect",
        &robot.endpoint,
        "--no-move",
    ]);
    assert!(ok, "{err}");
    for step in ["connect", "joints", "limits", "home", "camera"] {
        assert!(out.contains(&format!("ok  {step}")), "{step}: {out}");
    }
    assert!(out.contains("skipped (--no-move)"));
    std::thread::sleep(Duration::from_millis(100));
    assert!(
        robot.received().is_empty(),
        "a read-only check sent targets"
    );

    // A robot outside the safe range is not moved: the check stops at `limits`.
    let mut bent = HOME;
    bent[3] = -0.05;
    let robot = fake(bent);
    let (ok, out, err) = rb2(&[
        "robot",
        "check",
        "--backend",
        "ros2",
        "--connect",
        &robot.endpoint,
    ]);
    assert!(!ok);
    assert!(
        out.contains("ok  joints") && !out.contains("ok  limits"),
        "{out}"
    );
    assert!(
        err.contains("step limits") && err.contains("joint 3"),
        "{err}"
    );
    assert!(robot.received().is_empty());

    // No router: the first step fails, promptly.
    let dead = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        format!("tcp/127.0.0.1:{}", l.local_addr().unwrap().port())
    };
    let (ok, _, err) = rb2(&[
        "robot",
        "check",
        "--backend",
        "ros2",
        "--connect",
        &dead,
        "--wait-s",
        "0.5",
    ]);
    assert!(!ok);
    assert!(
        err.contains("step connect") && err.contains("cannot reach the router"),
        "{err}"
    );
    let (ok, _, err) = rb2(&["robot", "check", "--backend", "fci"]);
    assert!(!ok);
    assert!(err.contains("needs --robot"), "{err}");
}

#[test]
#[cfg_attr(
    rb2_no_franka_sim,
    ignore = "franka-sim is not installed (scripts/franka-sim-venv.sh)"
)]
fn day_one_check_over_fci_homes_the_simulated_fr3() {
    let sim = FciSim::start(&python().unwrap(), false).unwrap();
    let (ok, out, err) = rb2(&[
        "--json",
        "robot",
        "check",
        "--backend",
        "fci",
        "--robot",
        &sim.address,
        "--no-realtime",
    ]);
    assert!(ok, "{err}\n{}", sim.log());
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(report["connect"]["fci_version"], "V10");
    assert!(report["joints"]["source"].as_str().unwrap().contains("FCI"));
    assert_eq!(report["home"]["moved"], true);
    assert!(report["home"]["max_error_rad"].as_f64().unwrap() <= 0.01);
    assert!(report["camera"].is_null());
}

#[test]
fn ctrl_c_during_the_home_move_holds_the_arm_where_it_is() {
    // Far from home: the slow move takes about two seconds.
    let mut start = HOME;
    start[0] -= 1.0;
    let robot = fake(start);
    let child = Command::new(env!("CARGO_BIN_EXE_rb2"))
        .args([
            "robot",
            "check",
            "--backend",
            "ros2",
            "--connect",
            &robot.endpoint,
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Once the move is under way, Ctrl-C.
    let until = std::time::Instant::now() + Duration::from_secs(10);
    while robot.received().len() < 10 && std::time::Instant::now() < until {
        std::thread::sleep(Duration::from_millis(10));
    }
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("step home") && err.contains("interrupted"),
        "{err}"
    );
    std::thread::sleep(Duration::from_millis(100));
    let q = robot.joints();
    assert!((q[0] - HOME[0]).abs() > 0.1, "it went on home: {q:?}");
    let sent = robot.received().len();
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(
        robot.received().len(),
        sent,
        "it kept sending after the hold"
    );
    assert_eq!(robot.joints(), q);
}
