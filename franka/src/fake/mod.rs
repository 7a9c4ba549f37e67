//! A fake FR3 behind a Zenoh router on loopback, for tests of the ROS 2 backend and of
//! `rb2 robot check` (feature `fake-robot`; never in a lab's build).
//!
//! The router listens on `127.0.0.1` only, multicast scouting off, as `rmw_zenohd` would on
//! the robot's PC. Its "driver" publishes franka_ros2's merged `/joint_states` (the seven arm
//! joints and a finger) every 10 ms, with rmw_zenoh's attachment when asked, and moves its
//! joints to the single point of each `JointTrajectory` it hears, keeping every received
//! sample (key, attachment, message) for the test to inspect; with a camera key it also
//! publishes a small camera frame every 30 ms. [`fci_sim`] runs PyPI's
//! `franka-sim` as the robot of an FCI backend test.

pub mod fci_sim;

use std::net::TcpListener;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use rb2_robot::franka::DOF;
use rb2_robot::ros2::msg::{self, Header, Image, JointState, JointTrajectory};
use rb2_robot::ros2::rmw::Attachment;
use zenoh::Wait;

/// One trajectory sample the fake heard: its key, attachment and decoded message (`None`
/// when its bytes did not decode).
pub type Received = (String, Option<Vec<u8>>, Option<JointTrajectory>);

/// What the fake's keys are and how it publishes.
#[derive(Debug, Clone)]
pub struct FakeSetup {
    pub state_key: String,
    pub command_key: String,
    /// An rmw_zenoh attachment on every joint-state sample.
    pub attach: bool,
    pub start: [f64; DOF],
    /// A camera on this key: a 32×24 rgb8 `Image` every 30 ms.
    pub camera_key: Option<String>,
}

/// A running fake robot; dropping it stops its driver and closes the router.
pub struct FakeFr3 {
    session: zenoh::Session,
    /// The router's endpoint, for the backend's `connect`.
    pub endpoint: String,
    q: Arc<Mutex<[f64; DOF]>>,
    received: Arc<Mutex<Vec<Received>>>,
    publishing: Arc<AtomicBool>,
    closed: Arc<AtomicBool>,
    _sub: zenoh::pubsub::Subscriber<()>,
}

fn guard<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl FakeFr3 {
    pub fn start(setup: FakeSetup) -> Result<FakeFr3, String> {
        let port = TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map_err(|e| format!("no free port: {e}"))?
            .port();
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let mut c = zenoh::Config::default();
        for (k, v) in [
            ("mode", r#""router""#.to_string()),
            ("listen/endpoints", format!(r#"["{endpoint}"]"#)),
            ("scouting/multicast/enabled", "false".into()),
        ] {
            c.insert_json5(k, &v).map_err(|e| format!("{k}: {e}"))?;
        }
        let session = zenoh::open(c).wait().map_err(|e| e.to_string())?;
        let q = Arc::new(Mutex::new(setup.start));
        let received = Arc::new(Mutex::new(Vec::new()));
        let sub = {
            let (q, received) = (q.clone(), received.clone());
            session
                .declare_subscriber(setup.command_key.clone())
                .callback(move |s| {
                    let traj = msg::decode::<JointTrajectory>(&s.payload().to_bytes()).ok();
                    if let Some(p) = traj.as_ref().and_then(|t| t.points.first())
                        && let Ok(target) = <[f64; DOF]>::try_from(p.positions.as_slice())
                    {
                        *guard(&q) = target;
                    }
                    guard(&received).push((
                        s.key_expr().to_string(),
                        s.attachment().map(|a| a.to_bytes().to_vec()),
                        traj,
                    ));
                })
                .wait()
                .map_err(|e| e.to_string())?
        };
        let publishing = Arc::new(AtomicBool::new(true));
        let closed = Arc::new(AtomicBool::new(false));
        {
            let (session, q) = (session.clone(), q.clone());
            let (publishing, closed) = (publishing.clone(), closed.clone());
            std::thread::spawn(move || {
                let mut name: Vec<String> = (1..=DOF).map(|i| format!("fr3_joint{i}")).collect();
                // franka_ros2 merges the gripper's fingers into the arm's message.
                name.push("fr3_finger_joint1".into());
                let mut seq = 0i64;
                let frame = msg::encode(&Image {
                    header: Header::default(),
                    height: 24,
                    width: 32,
                    encoding: "rgb8".into(),
                    is_bigendian: 0,
                    step: 32 * 3,
                    data: (0..24 * 32 * 3).map(|i| (i % 251) as u8).collect(),
                })
                .unwrap_or_default();
                while !closed.load(Ordering::Relaxed) {
                    std::thread::sleep(Duration::from_millis(10));
                    if !publishing.load(Ordering::Relaxed) {
                        continue;
                    }
                    let mut position = guard(&q).to_vec();
                    position.push(0.04);
                    let m = JointState {
                        header: Header::default(),
                        name: name.clone(),
                        position,
                        velocity: vec![0.0; DOF + 1],
                        effort: Vec::new(),
                    };
                    let Ok(bytes) = msg::encode(&m) else { return };
                    seq += 1;
                    let put = session.put(&setup.state_key, bytes);
                    let put = match setup.attach {
                        true => put.attachment(
                            Attachment {
                                sequence_number: seq,
                                source_timestamp_ns: seq * 10_000_000,
                                source_gid: [7; 16],
                            }
                            .encode()
                            .to_vec(),
                        ),
                        false => put,
                    };
                    if put.wait().is_err() {
                        return;
                    }
                    if let Some(key) = &setup.camera_key
                        && seq % 3 == 0
                        && session.put(key, frame.clone()).wait().is_err()
                    {
                        return;
                    }
                }
            });
        }
        Ok(FakeFr3 {
            session,
            endpoint,
            q,
            received,
            publishing,
            closed,
            _sub: sub,
        })
    }

    /// Every trajectory sample heard so far.
    pub fn received(&self) -> Vec<Received> {
        guard(&self.received).clone()
    }

    /// The joint positions the fake reports.
    pub fn joints(&self) -> [f64; DOF] {
        *guard(&self.q)
    }

    /// Publishes `bytes` on `key` once, as another node of the robot's graph would (a
    /// camera, a hostile sample).
    pub fn put(&self, key: &str, bytes: Vec<u8>) -> Result<(), String> {
        self.session
            .put(key, bytes)
            .wait()
            .map_err(|e| e.to_string())
    }

    /// Pauses or resumes `/joint_states` (a driver that died, a cable pulled).
    pub fn set_publishing(&self, on: bool) {
        self.publishing.store(on, Ordering::Relaxed);
    }
}

impl Drop for FakeFr3 {
    fn drop(&mut self) {
        self.closed.store(true, Ordering::Relaxed);
    }
}
