//! The ROS 2 backend against a fake FR3 on loopback: a Zenoh router on 127.0.0.1 (as
//! `rmw_zenohd` is) with a "robot" that publishes `/joint_states` as franka_ros2 does — the
//! bytes rclpy serialised (`robot/tests/golden/ros2/`), rmw_zenoh's key with the wheels' type
//! hash, Python Zenoh's attachment layout — and tracks every trajectory point it receives,
//! checking its key, attachment and CDR on the way in. Multicast scouting is off everywhere.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::disallowed_methods)] // fixtures

use std::net::TcpListener;
use std::time::{Duration, Instant};

use rb2_franka::BackendError;
use rb2_franka::fake::{FakeFr3, FakeSetup, Received};
use rb2_franka::{Ros2Backend, Ros2Config};
use rb2_protocol::task::{Task, TaskInstance};
use rb2_robot::backend::RobotBackend;
use rb2_robot::franka::{DOF, HOME};
use rb2_robot::ros2::msg::{self, JointState};
use rb2_robot::ros2::rmw::{Attachment, KeyMapping};

fn golden(name: &str) -> String {
    let path = format!(
        "{}/../robot/tests/golden/ros2/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The hash the PyPI wheels' type description gives `name` (never this crate's constant).
fn wheel_hash(name: &str) -> String {
    golden("type_hashes.txt")
        .lines()
        .find_map(|l| l.strip_prefix(name)?.strip_prefix(' ').map(str::to_string))
        .unwrap_or_else(|| panic!("no hash for {name}"))
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// The fake FR3 publishing on `state_key` and hearing `command_key`.
fn fake(state_key: String, command_key: String, attach: bool, start: [f64; DOF]) -> FakeFr3 {
    FakeFr3::start(FakeSetup {
        state_key,
        command_key,
        attach,
        start,
        camera_key: None,
    })
    .expect("the fake robot starts")
}

fn rmw_keys() -> (String, String) {
    (
        format!(
            "0/joint_states/sensor_msgs::msg::dds_::JointState_/{}",
            wheel_hash("sensor_msgs/msg/JointState")
        ),
        format!(
            "0/fr3_arm_controller/joint_trajectory/trajectory_msgs::msg::dds_::JointTrajectory_/{}",
            wheel_hash("trajectory_msgs/msg/JointTrajectory")
        ),
    )
}

fn instance() -> TaskInstance {
    Task::Pouring.protocol().test_set(0).remove(0)
}

/// A start pose a little away from the task's, inside every limit.
fn near_home() -> [f64; DOF] {
    let mut q = HOME;
    q[0] += 0.1;
    q[3] -= 0.05;
    q
}

#[test]
fn an_episode_over_rmw_zenoh_homes_tracks_targets_and_speaks_rmw_zenohs_wire() {
    let (state_key, command_key) = rmw_keys();
    let robot = fake(state_key, command_key.clone(), true, near_home());
    let mut backend =
        Ros2Backend::connect(Ros2Config::fr3(vec![robot.endpoint.clone()])).expect("connects");
    assert_eq!(backend.control_hz(), 30);

    // Day one: the reading is franka_ros2's merged message, the arm's joints by name.
    let first = backend
        .wait_for_state(Duration::from_secs(5))
        .expect("a reading");
    assert_eq!(first.positions, near_home());

    // reset: a slow move to the task's start pose, every step within the speed budget.
    let started = Instant::now();
    backend.reset(&instance(), 0).expect("homes");
    let homed_in = started.elapsed();
    let q = robot.joints();
    assert!(
        q.iter().zip(&HOME).all(|(a, b)| (a - b).abs() <= 0.01),
        "{q:?}"
    );
    // 0.1 rad at a quarter of the FR3's 2.62 rad/s takes five 30 Hz periods: not one jump.
    assert!(homed_in >= Duration::from_millis(150), "{homed_in:?}");

    // An episode: small steps from the start pose, paced at 30 Hz.
    let before = robot.received().len();
    let t0 = Instant::now();
    let mut target = HOME;
    for _ in 0..15 {
        target[6] += 0.005;
        backend.apply(&target).expect("a safe target is sent");
    }
    let took = t0.elapsed();
    assert!(
        took >= Duration::from_millis(15 * 33 - 40),
        "{took:?} for 15 periods"
    );
    let state = backend.joint_state().expect("fresh");
    std::thread::sleep(Duration::from_millis(50));
    let got = robot.received();
    assert_eq!(got.len() - before, 15);
    assert!(
        (state.positions[6] - target[6]).abs() < 0.02,
        "{:?}",
        state.positions
    );

    // The wire: rmw_zenoh's key with the wheels' hash, its attachment, rclpy-readable CDR.
    let mut last_seq = 0;
    for (key, attachment, traj) in &got {
        let traj = traj.as_ref().expect("the trajectory decodes");
        assert_eq!(key, &command_key);
        let a = Attachment::decode(attachment.as_deref().expect("an attachment")).unwrap();
        assert_eq!(
            a.sequence_number,
            last_seq + 1,
            "sequence numbers from 1, no gaps"
        );
        last_seq = a.sequence_number;
        assert_eq!(a.source_gid, got_gid(&got));
        assert!(a.source_timestamp_ns > 1_700_000_000_000_000_000);
        let names: Vec<String> = (1..=7).map(|i| format!("fr3_joint{i}")).collect();
        assert_eq!(traj.joint_names, names);
        assert_eq!(traj.points.len(), 1);
        let p = &traj.points[0];
        assert_eq!(p.positions.len(), DOF);
        // A little over one period (33.3 ms), so the controller interpolates.
        assert_eq!(p.time_from_start.sec, 0);
        assert!((34_000_000..60_000_000).contains(&p.time_from_start.nanosec));
    }
    let (key, _, last) = got.last().unwrap();
    assert_eq!(key, &command_key);
    assert_eq!(last.as_ref().unwrap().points[0].positions, target.to_vec());
    assert_eq!(backend.dropped().0, 0);
}

fn got_gid(got: &[Received]) -> [u8; 16] {
    Attachment::decode(got[0].1.as_deref().unwrap())
        .unwrap()
        .source_gid
}

#[test]
fn unsafe_targets_are_never_sent_and_the_backend_holds_its_position() {
    let (state_key, command_key) = rmw_keys();
    let robot = fake(state_key, command_key, true, HOME);
    let mut cfg = Ros2Config::fr3(vec![robot.endpoint.clone()]);
    // A box of ±3 cm around the start pose's TCP: turning the base 0.2 rad leaves it.
    let p = rb2_robot::franka::fk_tcp(&HOME).translation.vector;
    cfg.motion.safety.workspace = [p.x, p.y, p.z].map(|c| [c - 0.03, c + 0.03]);
    let mut backend = Ros2Backend::connect(cfg).expect("connects");
    backend.wait_for_state(Duration::from_secs(5)).unwrap();

    let cases: [(&str, usize, f64); 5] = [
        ("not finite", 2, f64::NAN),
        ("outside", 3, -0.01),
        // Inside a Panda's joint-6 range, below an FR3's (0.5445 rad).
        ("outside", 5, 0.3),
        // The flange's own turn: the TCP stays put, the step is too large.
        ("moves", 6, HOME[6] + 0.2),
        ("workspace", 0, HOME[0] + 0.2),
    ];
    for (words, joint, value) in cases {
        backend.reset(&instance(), 0).expect("homes again");
        // The episode's first, good target; then the bad one.
        backend.apply(&HOME).expect("a safe target is sent");
        std::thread::sleep(Duration::from_millis(60));
        let sent = robot.received().len();
        let mut bad = HOME;
        bad[joint] = value;
        let err = backend.apply(&bad).unwrap_err().to_string();
        assert!(err.contains(words), "{words}: {err}");
        std::thread::sleep(Duration::from_millis(60));
        let got = robot.received();
        // Only the hold was sent: the measured position, never the bad target.
        assert_eq!(got.len(), sent + 1, "{words}");
        assert_eq!(
            got.last().unwrap().2.as_ref().unwrap().points[0].positions,
            HOME.to_vec()
        );
        let again = backend.apply(&HOME).unwrap_err().to_string();
        assert!(
            again.contains("stopped") && again.contains("reset"),
            "{again}"
        );
    }
}

#[test]
fn a_lost_link_stops_the_backend_and_reset_waits_for_it() {
    let (state_key, command_key) = rmw_keys();
    let robot = fake(state_key, command_key, true, HOME);
    let mut cfg = Ros2Config::fr3(vec![robot.endpoint.clone()]);
    cfg.connect_timeout = Duration::from_millis(600);
    cfg.motion.first_reading = Duration::from_millis(600);
    let mut backend = Ros2Backend::connect(cfg).expect("connects");
    backend.wait_for_state(Duration::from_secs(5)).unwrap();
    backend.apply(&HOME).expect("sent");

    robot.set_publishing(false);
    std::thread::sleep(Duration::from_millis(400));
    let sent = robot.received().len();
    let err = backend.apply(&HOME).unwrap_err().to_string();
    assert!(err.contains("ms old") && err.contains("lost"), "{err}");
    assert!(backend.joint_state().is_err());
    assert!(backend.reset(&instance(), 0).is_err(), "no state, no move");
    assert_eq!(
        robot.received().len(),
        sent,
        "nothing sent without a reading"
    );

    robot.set_publishing(true);
    backend
        .reset(&instance(), 0)
        .expect("moves once the readings are back");
    backend.apply(&HOME).expect("and takes targets again");

    // A backend that never commanded the robot sends nothing when it closes.
    let idle = Ros2Backend::connect(Ros2Config::fr3(vec![robot.endpoint.clone()])).unwrap();
    idle.wait_for_state(Duration::from_secs(5)).unwrap();
    std::thread::sleep(Duration::from_millis(60));
    let sent = robot.received().len();
    drop(idle);
    std::thread::sleep(Duration::from_millis(100));
    assert_eq!(robot.received().len(), sent);
}

#[test]
fn bad_samples_are_counted_and_dropped_never_used() {
    let (state_key, command_key) = rmw_keys();
    let robot = fake(state_key.clone(), command_key, true, HOME);
    robot.set_publishing(false);
    let backend =
        Ros2Backend::connect(Ros2Config::fr3(vec![robot.endpoint.clone()])).expect("connects");
    let mut wrong_joints: JointState =
        msg::decode(&hex::decode(golden("rclpy_joint_state.hex").trim()).unwrap()).unwrap();
    wrong_joints.velocity = vec![0.0; DOF];
    wrong_joints.name[6] = "panda_joint7".into();
    let mut short = wrong_joints.clone();
    short.name[6] = "fr3_joint7".into();
    short.velocity.pop();
    let mut nan = short.clone();
    nan.velocity = vec![0.0; DOF];
    nan.position[0] = f64::NAN;
    std::thread::sleep(Duration::from_millis(300));
    for payload in [
        msg::encode(&wrong_joints).unwrap(),
        msg::encode(&short).unwrap(),
        msg::encode(&nan).unwrap(),
        vec![0, 1, 0, 0, 9],
        b"not cdr".to_vec(),
    ] {
        robot.put(&state_key, payload).unwrap();
    }
    let until = Instant::now() + Duration::from_secs(5);
    while backend.dropped().0 < 5 && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(10));
    }
    let (dropped, last) = backend.dropped();
    assert_eq!(dropped, 5, "{last:?}");
    assert!(matches!(
        backend.wait_for_state(Duration::from_millis(100)),
        Err(BackendError::NoReading { .. })
    ));
}

#[test]
fn the_bridge_mapping_uses_plain_topic_keys_without_attachments() {
    let robot = fake(
        "joint_states".into(),
        "fr3_arm_controller/joint_trajectory".into(),
        false,
        HOME,
    );
    let mut cfg = Ros2Config::fr3(vec![robot.endpoint.clone()]);
    cfg.mapping = KeyMapping::Bridge;
    let mut backend = Ros2Backend::connect(cfg).expect("connects");
    backend.wait_for_state(Duration::from_secs(5)).unwrap();
    backend.apply(&HOME).expect("sent");
    std::thread::sleep(Duration::from_millis(60));
    let got = robot.received();
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].0, "fr3_arm_controller/joint_trajectory");
    assert_eq!(got[0].1, None);
}

#[test]
fn no_router_is_a_clear_error_not_a_hang() {
    let mut cfg = Ros2Config::fr3(vec![format!("tcp/127.0.0.1:{}", free_port())]);
    cfg.connect_timeout = Duration::from_millis(300);
    let started = Instant::now();
    let err = Ros2Backend::connect(cfg)
        .err()
        .expect("no router")
        .to_string();
    assert!(err.contains("cannot reach the router"), "{err}");
    assert!(started.elapsed() < Duration::from_secs(10));
    let mut bad_topic = Ros2Config::fr3(vec!["tcp/127.0.0.1:7447".into()]);
    bad_topic.command = "/fr3/*".into();
    let err = Ros2Backend::connect(bad_topic).err().unwrap().to_string();
    assert!(err.contains("\"/fr3/*\""), "{err}");
}

#[test]
fn the_camera_topic_becomes_a_120x160_observation() {
    let (state_key, command_key) = rmw_keys();
    let robot = fake(state_key, command_key, true, HOME);
    let mut cfg = Ros2Config::fr3(vec![robot.endpoint.clone()]);
    let mut no_camera = Ros2Backend::connect(cfg.clone()).expect("connects");
    let err = no_camera.capture().unwrap_err().to_string();
    assert!(err.contains("no camera configured"), "{err}");
    cfg.camera = Some("/camera/color/image_raw".into());
    let mut backend = Ros2Backend::connect(cfg).expect("connects");
    assert!(
        backend
            .capture()
            .unwrap_err()
            .to_string()
            .contains("no /camera/color/image_raw")
    );
    // rclpy's 3×2 rgb8 frame (pixel bytes 0..18), on rmw_zenoh's key with the wheels' hash.
    let key = format!(
        "0/camera/color/image_raw/sensor_msgs::msg::dds_::Image_/{}",
        wheel_hash("sensor_msgs/msg/Image")
    );
    let bytes = hex::decode(golden("rclpy_image.hex").trim()).unwrap();
    let until = Instant::now() + Duration::from_secs(5);
    let image = loop {
        robot.put(&key, bytes.clone()).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        match backend.capture() {
            Ok(image) => break image,
            Err(e) if Instant::now() > until => panic!("{e}"),
            Err(_) => {}
        }
    };
    assert_eq!((image.width, image.height), (160, 120));
    assert_eq!(image.pixel(0, 0), Some([0, 1, 2]));
    assert_eq!(image.pixel(159, 119), Some([15, 16, 17]));
    assert_eq!(image.pixel(80, 30), Some([3, 4, 5]));
}

#[test]
fn a_halt_stops_the_episode_and_holds_the_measured_position() {
    let (state_key, command_key) = rmw_keys();
    let robot = fake(state_key, command_key, true, HOME);
    let mut backend =
        Ros2Backend::connect(Ros2Config::fr3(vec![robot.endpoint.clone()])).expect("connects");
    backend.wait_for_state(Duration::from_secs(5)).unwrap();
    let mut target = HOME;
    for _ in 0..5 {
        target[6] += 0.01;
        backend.apply(&target).unwrap();
    }
    std::thread::sleep(Duration::from_millis(60));
    let halt = backend.halt_handle();
    halt.store(true, std::sync::atomic::Ordering::SeqCst);
    let sent = robot.received().len();
    target[6] += 0.01;
    let err = backend.apply(&target).unwrap_err().to_string();
    assert!(err.contains("interrupted"), "{err}");
    std::thread::sleep(Duration::from_millis(60));
    let got = robot.received();
    assert_eq!(got.len(), sent + 1, "only the hold");
    let hold = &got.last().unwrap().2.as_ref().unwrap().points[0].positions;
    assert!((hold[6] - (HOME[6] + 0.05)).abs() < 1e-9, "{hold:?}");
    // Sticky: even a reset does not move the robot again.
    let again = backend.reset(&instance(), 0).unwrap_err().to_string();
    assert!(again.contains("interrupted"), "{again}");
    assert!(backend.apply(&HOME).is_err());
    std::thread::sleep(Duration::from_millis(60));
    let after = robot.received();
    assert_eq!(after.len(), got.len(), "nothing moved after the halt");
}
