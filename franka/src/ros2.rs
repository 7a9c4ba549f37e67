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
//! Every target passes [`Safety`] first, and the backend stops — publishes the measured
//! position as its last target, so the controller holds there, and refuses further targets
//! until the next `reset` — on a target that breaks a rule, on a joint reading older than
//! `state_timeout` (the link or the driver is gone), on a control period missed by more than
//! a period, and when it is dropped (the process ends, Ctrl-C included).
//!
//! Samples from the network are checked, not trusted: a payload over `max_message_bytes` is
//! refused by Zenoh itself, and one that does not decode, names other joints or carries a
//! non-finite value is counted and dropped, never used.

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use rb2_protocol::task::TaskInstance;
use rb2_robot::backend::{JointState as Reading, RobotBackend};
use rb2_robot::error::RobotError;
use rb2_robot::franka::DOF;
use rb2_robot::render::{DEFAULT_HEIGHT, DEFAULT_WIDTH, Image};
use rb2_robot::ros2::msg::{self, CdrError, Duration as RosDuration, Header};
use rb2_robot::ros2::rmw::{
    Attachment, GID_LEN, IMAGE, JOINT_STATE, JOINT_TRAJECTORY, KeyMapping, RmwError,
};
use rb2_robot::ros2::{JointTrajectory, JointTrajectoryPoint, camera};
use rb2_robot::scene::PrivilegedState;
use zenoh::Wait;

use crate::safety::{Safety, SafetyError};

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
    pub control_hz: u32,
    /// A joint reading older than this means the link or the driver is gone.
    pub state_timeout: Duration,
    /// A camera frame older than this is not handed to a policy.
    pub image_timeout: Duration,
    /// How long opening the session may wait for the router.
    pub connect_timeout: Duration,
    /// The slow move of `reset` must reach its pose within this time...
    pub home_timeout: Duration,
    /// ...to within this distance on every joint (rad).
    pub home_tolerance_rad: f64,
    pub safety: Safety,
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
            control_hz: 30,
            state_timeout: Duration::from_millis(250),
            image_timeout: Duration::from_millis(500),
            connect_timeout: Duration::from_secs(5),
            home_timeout: Duration::from_secs(30),
            home_tolerance_rad: 0.01,
            safety: Safety::default(),
            max_message_bytes: 32 << 20,
        }
    }
}

/// What went wrong talking to the robot.
#[derive(Debug, thiserror::Error)]
pub enum Ros2Error {
    #[error("ROS 2 backend settings: {0}")]
    Settings(String),
    #[error("Zenoh: {what}: {why}")]
    Zenoh { what: &'static str, why: String },
    #[error(transparent)]
    Rmw(#[from] RmwError),
    #[error("{0}")]
    Cdr(#[from] CdrError),
    #[error("unsafe target, not sent: {0}")]
    Safety(#[from] SafetyError),
    #[error("no {topic} reading yet (is the driver running and the router reachable?)")]
    NoReading { topic: String },
    #[error(
        "the last {topic} reading is {age_ms} ms old (limit {limit_ms} ms): link or driver lost"
    )]
    Stale {
        topic: String,
        age_ms: u128,
        limit_ms: u128,
    },
    #[error("control period missed by {late_ms} ms (a period is {period_ms} ms)")]
    Deadline { late_ms: u128, period_ms: u128 },
    #[error("the move to the start pose did not arrive within {0:?} (joint {1} is {2:.4} rad off)")]
    HomeTimeout(Duration, usize, f64),
    #[error("the backend stopped ({0}); reset to go on")]
    Stopped(String),
    #[error("this backend has no camera topic configured")]
    NoCamera,
    #[error(
        "a real robot's task metric is the operator's reading, entered at the end of the \
         episode (rb2 campaign run asks for it); the backend cannot measure it"
    )]
    MetricIsTheOperators,
}

impl From<Ros2Error> for RobotError {
    fn from(e: Ros2Error) -> RobotError {
        RobotError::Backend(e.to_string())
    }
}

fn zenoh_err(what: &'static str) -> impl FnOnce(zenoh::Error) -> Ros2Error {
    move |e| Ros2Error::Zenoh {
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

/// A Franka behind franka_ros2, driven over Zenoh.
pub struct Ros2Backend {
    cfg: Ros2Config,
    publisher: zenoh::pubsub::Publisher<'static>,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    inbox: Arc<Mutex<Inbox>>,
    gid: [u8; GID_LEN],
    seq: i64,
    /// The last target sent (the next one's step is measured from it).
    last_target: Option<[f64; DOF]>,
    next_tick: Option<Instant>,
    stopped: Option<String>,
    session: zenoh::Session,
}

impl Ros2Backend {
    /// Opens a client session to the router and subscribes; fails if no router answers
    /// within `connect_timeout`.
    pub fn connect(cfg: Ros2Config) -> Result<Ros2Backend, Ros2Error> {
        cfg.safety.validate()?;
        if cfg.connect.is_empty() {
            return Err(Ros2Error::Settings(
                "no router endpoint to connect to".into(),
            ));
        }
        if cfg.control_hz == 0 || cfg.control_hz > 1000 {
            return Err(Ros2Error::Settings(format!(
                "control rate {} Hz is not in 1..=1000",
                cfg.control_hz
            )));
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
        Ok(Ros2Backend {
            cfg,
            publisher,
            _subscribers: subscribers,
            inbox,
            gid,
            seq: 0,
            last_target: None,
            next_tick: None,
            stopped: None,
            session,
        })
    }

    /// The configuration in force.
    pub fn config(&self) -> &Ros2Config {
        &self.cfg
    }

    /// Samples dropped so far because they did not check out, and why the last one was.
    pub fn dropped(&self) -> (u64, Option<String>) {
        let inbox = lock(&self.inbox);
        (inbox.dropped, inbox.last_drop.clone())
    }

    /// Waits up to `timeout` for a fresh joint reading.
    pub fn wait_for_state(&self, timeout: Duration) -> Result<Reading, Ros2Error> {
        let until = Instant::now() + timeout;
        loop {
            match self.fresh_state() {
                Ok(r) => return Ok(r),
                Err(e) if Instant::now() >= until => return Err(e),
                Err(_) => std::thread::sleep(Duration::from_millis(5)),
            }
        }
    }

    fn fresh_state(&self) -> Result<Reading, Ros2Error> {
        let joints = lock(&self.inbox).joints;
        let Some((at, r)) = joints else {
            return Err(Ros2Error::NoReading {
                topic: self.cfg.joint_states.clone(),
            });
        };
        let age = at.elapsed();
        if age > self.cfg.state_timeout {
            return Err(Ros2Error::Stale {
                topic: self.cfg.joint_states.clone(),
                age_ms: age.as_millis(),
                limit_ms: self.cfg.state_timeout.as_millis(),
            });
        }
        Ok(r)
    }

    fn period(&self) -> Duration {
        Duration::from_secs_f64(1.0 / f64::from(self.cfg.control_hz))
    }

    /// Publishes one single-point trajectory to `target` (no checks: callers check).
    fn send(&mut self, target: &[f64; DOF]) -> Result<(), Ros2Error> {
        let ahead = self.period().mul_f64(1.2);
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
                    sec: 0,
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
        put.wait().map_err(zenoh_err("cannot publish the target"))?;
        self.last_target = Some(*target);
        Ok(())
    }

    /// Stops: if this backend has sent targets, the measured position becomes the last one
    /// (the controller holds it there); nothing more is sent until `reset`. A backend that
    /// never commanded the robot sends nothing (`rb2 robot check --no-move` stays read-only).
    pub fn stop(&mut self, why: &str) {
        if self.stopped.is_none() {
            if self.last_target.is_some()
                && let Ok(r) = self.fresh_state()
            {
                let _ = self.send(&r.positions);
            }
            self.stopped = Some(why.to_string());
        }
    }

    fn fail(&mut self, e: Ros2Error) -> Ros2Error {
        self.stop(&e.to_string());
        e
    }

    /// One control period's target, checked, sent, then paced to the period.
    pub fn track(&mut self, target: &[f64; DOF]) -> Result<(), Ros2Error> {
        if let Some(why) = &self.stopped {
            return Err(Ros2Error::Stopped(why.clone()));
        }
        let measured = self.fresh_state().map_err(|e| self.fail(e))?;
        let from = self.last_target.unwrap_or(measured.positions);
        if let Err(e) = self.cfg.safety.check(target, &from, self.cfg.control_hz) {
            return Err(self.fail(e.into()));
        }
        self.send(target).map_err(|e| self.fail(e))?;
        self.pace()
    }

    /// Sleeps to the end of this control period; a period overrun by more than a whole
    /// period stops the backend.
    fn pace(&mut self) -> Result<(), Ros2Error> {
        let period = self.period();
        let now = Instant::now();
        let tick = self.next_tick.map_or(now + period, |t| t + period);
        if now > tick + period {
            let late = now - tick;
            return Err(self.fail(Ros2Error::Deadline {
                late_ms: late.as_millis(),
                period_ms: period.as_millis(),
            }));
        }
        if let Some(wait) = tick.checked_duration_since(now) {
            std::thread::sleep(wait);
        }
        self.next_tick = Some(tick);
        Ok(())
    }

    /// A slow move to `goal` within the safety budget, until every joint is within the
    /// tolerance (or the time limit stops it).
    pub fn move_to(&mut self, goal: &[f64; DOF]) -> Result<(), Ros2Error> {
        self.cfg.safety.check_pose(goal)?;
        let start = self.wait_for_state(self.cfg.state_timeout.max(self.cfg.connect_timeout))?;
        self.cfg.safety.check_pose(&start.positions).map_err(|e| {
            Ros2Error::Settings(format!(
                "the robot stands outside the safe range, move it by hand first: {e}"
            ))
        })?;
        // Only a reachable robot in a safe pose clears a stop.
        self.stopped = None;
        self.last_target = None;
        self.next_tick = None;
        let until = Instant::now() + self.cfg.home_timeout;
        loop {
            let now = self.fresh_state().map_err(|e| self.fail(e))?;
            let off = now
                .positions
                .iter()
                .zip(goal)
                .map(|(q, g)| (q - g).abs())
                .enumerate()
                .fold((0, 0.0), |m, (j, d)| if d > m.1 { (j, d) } else { m });
            if off.1 <= self.cfg.home_tolerance_rad {
                self.next_tick = None;
                return Ok(());
            }
            if Instant::now() >= until {
                return Err(self.fail(Ros2Error::HomeTimeout(self.cfg.home_timeout, off.0, off.1)));
            }
            let from = self.last_target.unwrap_or(now.positions);
            let next = self.cfg.safety.toward(&from, goal, self.cfg.control_hz);
            self.track(&next)?;
        }
    }

    /// The latest camera frame as it arrived (checked, at most `image_timeout` old).
    pub fn latest_image(&self) -> Result<msg::Image, Ros2Error> {
        let Some(topic) = &self.cfg.camera else {
            return Err(Ros2Error::NoCamera);
        };
        let guard = lock(&self.inbox);
        let Some((at, image)) = &guard.image else {
            return Err(Ros2Error::NoReading {
                topic: topic.clone(),
            });
        };
        let age = at.elapsed();
        if age > self.cfg.image_timeout {
            return Err(Ros2Error::Stale {
                topic: topic.clone(),
                age_ms: age.as_millis(),
                limit_ms: self.cfg.image_timeout.as_millis(),
            });
        }
        Ok(image.clone())
    }

    /// The latest camera frame as an observation of `width`×`height`.
    pub fn frame(&self, width: u32, height: u32) -> Result<Image, Ros2Error> {
        Ok(camera::observation(&self.latest_image()?, width, height)?)
    }

    /// The Zenoh session (its id names this backend's publisher).
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }
}

impl Drop for Ros2Backend {
    fn drop(&mut self) {
        self.stop("the backend was closed");
    }
}

impl RobotBackend for Ros2Backend {
    fn control_hz(&self) -> u32 {
        self.cfg.control_hz
    }

    /// Moves slowly to the task's start pose; placing the object is the operator's step,
    /// prompted by the campaign runner.
    fn reset(&mut self, instance: &TaskInstance, _seed: u64) -> Result<(), RobotError> {
        let start = rb2_robot::tasks::start_configuration(instance.task);
        Ok(self.move_to(&start)?)
    }

    fn apply(&mut self, targets: &[f64; DOF]) -> Result<(), RobotError> {
        Ok(self.track(targets)?)
    }

    fn joint_state(&mut self) -> Result<Reading, RobotError> {
        Ok(self.fresh_state()?)
    }

    fn capture(&mut self) -> Result<Image, RobotError> {
        Ok(self.frame(DEFAULT_WIDTH, DEFAULT_HEIGHT)?)
    }

    fn metric(&self) -> Result<f64, RobotError> {
        Err(Ros2Error::MetricIsTheOperators.into())
    }

    fn privileged(&self) -> Option<PrivilegedState> {
        None
    }
}

/// A client session to the configured router only: no scouting, bounded samples.
fn client_config(cfg: &Ros2Config) -> Result<zenoh::Config, Ros2Error> {
    let mut z = zenoh::Config::default();
    let connect = serde_json::to_string(&cfg.connect)
        .map_err(|e| Ros2Error::Settings(format!("endpoints: {e}")))?;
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
            .map_err(|e| Ros2Error::Settings(format!("zenoh {key} = {value}: {e}")))?;
    }
    Ok(z)
}
