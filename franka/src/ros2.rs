//! The ROS 2 backend: a Franka FR3 driven by franka_ros2 (Jazzy), reached over Zenoh as a
//! client of rmw_zenoh's router (`rmw_zenohd`) or of zenoh-bridge-ros2dds.
//!
//! In: `/joint_states` (`sensor_msgs/JointState`, the arm's seven joints picked out by name
//! from the merged arm-and-gripper message) and, if configured, a camera topic
//! (`sensor_msgs/Image`, resized to the observation by area averaging). Out: one
//! single-point `trajectory_msgs/JointTrajectory` per control period on the joint trajectory
//! controller's topic, `time_from_start` a little over one period so the controller
//! interpolates between consecutive targets instead of stepping. Keys and attachments follow
//! [`rb2_robot::ros2::rmw`].
//!
//! The control discipline (safety checks, pacing, stops, the slow home move) is
//! [`crate::driver`]'s, shared with every backend: [`Ros2Backend`] is a
//! [`Driver`] over this module's [`Ros2Link`].
//!
//! Samples from the network are checked, not trusted: a payload over `max_message_bytes` is
//! refused by Zenoh itself, and one that does not decode, names other joints or carries a
//! non-finite value is counted and dropped, never used.

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use rb2_robot::backend::JointState as Reading;
use rb2_robot::franka::DOF;
use rb2_robot::render::{DEFAULT_HEIGHT, DEFAULT_WIDTH, Image};
use rb2_robot::ros2::msg::{self, Duration as RosDuration, Header};
use rb2_robot::ros2::rmw::{Attachment, GID_LEN, IMAGE, JOINT_STATE, JOINT_TRAJECTORY, KeyMapping};
use rb2_robot::ros2::{JointTrajectory, JointTrajectoryPoint, camera};
use zenoh::Wait;

use crate::driver::{Driver, Link, Motion};
use crate::error::BackendError;

/// The ROS 2 backend: the shared control discipline over a [`Ros2Link`].
pub type Ros2Backend = Driver<Ros2Link>;

/// Where the robot is and how to drive it.
#[derive(Debug, Clone)]
pub struct Ros2Config {
    /// Zenoh endpoints of the router, e.g. `tcp/192.168.1.10:7447` (rmw_zenohd's port).
    pub connect: Vec<String>,
    pub mapping: KeyMapping,
    pub joint_states: String,
    pub command: String,
    /// The camera's image topic; `None` for a backend without a camera.
    pub camera: Option<String>,
    /// The arm's joints in the robot's `/joint_states`, in the policy's joint order.
    pub joint_names: [String; DOF],
    /// A camera frame older than this is not handed to a policy.
    pub image_timeout: Duration,
    /// The observation's size (width, height) the frames are area-averaged to: 160×120 as
    /// RB2's, or what the campaign's policies were trained at.
    pub observation: (u32, u32),
    /// How long opening the session may wait for the router.
    pub connect_timeout: Duration,
    /// Control rate, timeouts and safety limits (an FR3's by default).
    pub motion: Motion,
    /// The largest sample Zenoh reassembles (a 1920×1080 RGB frame is 6.2 MB).
    pub max_message_bytes: usize,
}

impl Ros2Config {
    /// franka_ros2's FR3 defaults on rmw_zenoh domain 0: `/joint_states`, the joint
    /// trajectory controller of `moveit.launch.py`, joints `fr3_joint1`…`fr3_joint7`, 30 Hz.
    pub fn fr3(connect: Vec<String>) -> Ros2Config {
        Ros2Config {
            connect,
            mapping: KeyMapping::RmwZenoh { domain: 0 },
            joint_states: "/joint_states".into(),
            command: "/fr3_arm_controller/joint_trajectory".into(),
            camera: None,
            joint_names: std::array::from_fn(|i| format!("fr3_joint{}", i + 1)),
            image_timeout: Duration::from_millis(500),
            observation: (DEFAULT_WIDTH, DEFAULT_HEIGHT),
            connect_timeout: Duration::from_secs(5),
            motion: Motion::default(),
            max_message_bytes: 32 << 20,
        }
    }
}

fn zenoh_err(what: &'static str) -> impl FnOnce(zenoh::Error) -> BackendError {
    move |e| BackendError::Zenoh {
        what,
        why: e.to_string(),
    }
}

/// What the subscriptions last heard.
#[derive(Default)]
struct Inbox {
    joints: Option<(Instant, Reading)>,
    image: Option<(Instant, msg::Image)>,
    /// Samples dropped because they did not check out, and why the last one was.
    dropped: u64,
    last_drop: Option<String>,
}

impl Inbox {
    fn drop_sample(&mut self, why: String) {
        self.dropped += 1;
        self.last_drop = Some(why);
    }
}

fn lock(inbox: &Mutex<Inbox>) -> MutexGuard<'_, Inbox> {
    inbox.lock().unwrap_or_else(|p| p.into_inner())
}

/// The arm's reading from a `JointState`, joints picked by name.
fn reading(m: &msg::JointState, names: &[String; DOF]) -> Result<Reading, String> {
    if m.position.len() != m.name.len() || m.velocity.len() != m.name.len() {
        return Err(format!(
            "{} names, {} positions, {} velocities (want one of each per joint)",
            m.name.len(),
            m.position.len(),
            m.velocity.len()
        ));
    }
    let mut r = Reading {
        positions: [0.0; DOF],
        velocities: [0.0; DOF],
    };
    for (i, want) in names.iter().enumerate() {
        let Some(k) = m.name.iter().position(|n| n == want) else {
            return Err(format!("no joint {want:?} in {:?}", m.name));
        };
        let (Some(&q), Some(&dq)) = (m.position.get(k), m.velocity.get(k)) else {
            return Err(format!("joint {want:?} has no value"));
        };
        if !(q.is_finite() && dq.is_finite()) {
            return Err(format!("joint {want:?} is not finite ({q}, {dq})"));
        }
        if let (Some(p), Some(v)) = (r.positions.get_mut(i), r.velocities.get_mut(i)) {
            (*p, *v) = (q, dq);
        }
    }
    Ok(r)
}

/// The Zenoh side of the ROS 2 backend: the subscriptions' inbox and the command publisher.
pub struct Ros2Link {
    cfg: Ros2Config,
    publisher: zenoh::pubsub::Publisher<'static>,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    inbox: Arc<Mutex<Inbox>>,
    gid: [u8; GID_LEN],
    seq: i64,
    /// Held so the session outlives its publisher and subscribers.
    _session: zenoh::Session,
}

impl Driver<Ros2Link> {
    /// Opens a client session to the router and subscribes; fails if no router answers
    /// within `connect_timeout`.
    pub fn connect(cfg: Ros2Config) -> Result<Ros2Backend, BackendError> {
        let motion = cfg.motion.clone();
        motion.validate()?;
        Driver::new(Ros2Link::open(cfg)?, motion)
    }

    /// Samples dropped so far because they did not check out, and why the last one was.
    pub fn dropped(&self) -> (u64, Option<String>) {
        self.link().dropped()
    }

    /// The latest camera frame as it arrived (checked, at most `image_timeout` old).
    pub fn latest_image(&self) -> Result<msg::Image, BackendError> {
        self.link().latest_image()
    }

    /// The configuration in force.
    pub fn config(&self) -> &Ros2Config {
        &self.link().cfg
    }
}

impl Ros2Link {
    fn open(cfg: Ros2Config) -> Result<Ros2Link, BackendError> {
        if cfg.connect.is_empty() {
            return Err(BackendError::Settings(
                "no router endpoint to connect to".into(),
            ));
        }
        let command_key = cfg.mapping.publish_key(&cfg.command, &JOINT_TRAJECTORY)?;
        let state_key = cfg.mapping.subscribe_key(&cfg.joint_states, &JOINT_STATE)?;
        let image_key = match &cfg.camera {
            Some(t) => Some(cfg.mapping.subscribe_key(t, &IMAGE)?),
            None => None,
        };
        let session = zenoh::open(client_config(&cfg)?)
            .wait()
            .map_err(zenoh_err("cannot reach the router"))?;
        let inbox = Arc::new(Mutex::new(Inbox::default()));
        let mut subscribers = Vec::new();
        {
            let (inbox, names) = (inbox.clone(), cfg.joint_names.clone());
            subscribers.push(
                session
                    .declare_subscriber(state_key)
                    .callback(move |sample| {
                        let bytes = sample.payload().to_bytes();
                        let got = msg::decode::<msg::JointState>(&bytes)
                            .map_err(|e| e.to_string())
                            .and_then(|m| reading(&m, &names));
                        let mut inbox = lock(&inbox);
                        match got {
                            Ok(r) => inbox.joints = Some((Instant::now(), r)),
                            Err(why) => inbox.drop_sample(format!("joint state: {why}")),
                        }
                    })
                    .wait()
                    .map_err(zenoh_err("cannot subscribe to the joint states"))?,
            );
        }
        if let Some(key) = image_key {
            let inbox = inbox.clone();
            subscribers.push(
                session
                    .declare_subscriber(key)
                    .callback(move |sample| {
                        let bytes = sample.payload().to_bytes();
                        let got = msg::decode::<msg::Image>(&bytes).and_then(|m| {
                            m.check()?;
                            Ok(m)
                        });
                        let mut inbox = lock(&inbox);
                        match got {
                            Ok(m) => inbox.image = Some((Instant::now(), m)),
                            Err(why) => inbox.drop_sample(format!("image: {why}")),
                        }
                    })
                    .wait()
                    .map_err(zenoh_err("cannot subscribe to the camera"))?,
            );
        }
        let publisher = session
            .declare_publisher(command_key.clone())
            .wait()
            .map_err(zenoh_err("cannot declare the command publisher"))?;
        let digest = blake3::hash(
            format!("rb2-franka publisher\0{}\0{command_key}", session.zid()).as_bytes(),
        );
        let mut gid = [0u8; GID_LEN];
        gid.copy_from_slice(digest.as_bytes().get(..GID_LEN).unwrap_or(&[0; GID_LEN]));
        Ok(Ros2Link {
            cfg,
            publisher,
            _subscribers: subscribers,
            inbox,
            gid,
            seq: 0,
            _session: session,
        })
    }

    fn dropped(&self) -> (u64, Option<String>) {
        let inbox = lock(&self.inbox);
        (inbox.dropped, inbox.last_drop.clone())
    }

    fn latest_image(&self) -> Result<msg::Image, BackendError> {
        self.with_latest_image(|image| Ok(image.clone()))
    }

    /// `f` of the latest camera frame (checked, at most `image_timeout` old), under the
    /// inbox lock, so a frame is converted without being copied first.
    fn with_latest_image<T>(
        &self,
        f: impl FnOnce(&msg::Image) -> Result<T, BackendError>,
    ) -> Result<T, BackendError> {
        let Some(topic) = &self.cfg.camera else {
            return Err(BackendError::NoCamera);
        };
        let guard = lock(&self.inbox);
        let Some((at, image)) = &guard.image else {
            return Err(BackendError::NoReading {
                source_name: topic.clone(),
            });
        };
        let age = at.elapsed();
        if age > self.cfg.image_timeout {
            return Err(BackendError::Stale {
                source_name: topic.clone(),
                age_ms: age.as_millis(),
                limit_ms: self.cfg.image_timeout.as_millis(),
            });
        }
        f(image)
    }
}

impl Link for Ros2Link {
    fn source_name(&self) -> String {
        self.cfg.joint_states.clone()
    }

    fn reading(&self) -> Result<Option<(Instant, Reading)>, BackendError> {
        Ok(lock(&self.inbox).joints)
    }

    /// Publishes one single-point trajectory to `target`, a little over one period ahead.
    fn send(&mut self, target: &[f64; DOF]) -> Result<(), BackendError> {
        let period = Duration::from_secs_f64(1.0 / f64::from(self.cfg.motion.control_hz));
        let ahead = period.mul_f64(1.2);
        let traj = JointTrajectory {
            // A zero stamp: the controller starts the point on receipt.
            header: Header::default(),
            joint_names: self.cfg.joint_names.to_vec(),
            points: vec![JointTrajectoryPoint {
                positions: target.to_vec(),
                velocities: Vec::new(),
                accelerations: Vec::new(),
                effort: Vec::new(),
                time_from_start: RosDuration {
                    sec: i32::try_from(ahead.as_secs()).unwrap_or(i32::MAX),
                    nanosec: ahead.subsec_nanos(),
                },
            }],
        };
        let bytes = msg::encode(&traj)?;
        let put = self.publisher.put(bytes);
        let put = if self.cfg.mapping.has_attachment() {
            self.seq += 1;
            let now = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX));
            put.attachment(
                Attachment {
                    sequence_number: self.seq,
                    source_timestamp_ns: now,
                    source_gid: self.gid,
                }
                .encode()
                .to_vec(),
            )
        } else {
            put
        };
        put.wait().map_err(zenoh_err("cannot publish the target"))
    }

    fn frame(&self) -> Result<Image, BackendError> {
        let (width, height) = self.cfg.observation;
        self.with_latest_image(|image| Ok(camera::observation(image, width, height)?))
    }
}

/// A client session to the configured router only: no scouting, bounded samples.
fn client_config(cfg: &Ros2Config) -> Result<zenoh::Config, BackendError> {
    let mut z = zenoh::Config::default();
    let connect = serde_json::to_string(&cfg.connect)
        .map_err(|e| BackendError::Settings(format!("endpoints: {e}")))?;
    let settings = [
        ("mode", r#""client""#.to_string()),
        ("connect/endpoints", connect),
        ("scouting/multicast/enabled", "false".into()),
        (
            "connect/timeout_ms",
            cfg.connect_timeout.as_millis().to_string(),
        ),
        (
            "transport/link/rx/max_message_size",
            cfg.max_message_bytes.to_string(),
        ),
    ];
    for (key, value) in settings {
        z.insert_json5(key, &value)
            .map_err(|e| BackendError::Settings(format!("zenoh {key} = {value}: {e}")))?;
    }
    Ok(z)
}
