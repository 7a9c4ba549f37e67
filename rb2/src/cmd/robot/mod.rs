//! `rb2 robot check`: what a lab runs on its first day with a real Franka, before any
//! policy moves it, over FCI (`--backend fci --robot ADDRESS`) or ROS 2 (`--backend ros2
//! --connect ENDPOINT`). Step by step — connect to the robot, read its joints, check the pose
//! against the safety limits every target will face, a slow move to the ready pose (unless
//! `--no-move`), one camera frame saved as PNG — each printed as it passes, and the first that
//! fails ends the check with its reason and a non-zero exit.

pub mod operator;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use clap::{Args, Subcommand, ValueEnum};
use rb2_franka::{
    BackendError, Driver, FciBackend, FciConfig, Link, Motion, Ros2Backend, Ros2Config,
};
use rb2_robot::franka::{self, DOF};
use rb2_robot::render::{DEFAULT_HEIGHT, DEFAULT_WIDTH};
use rb2_robot::ros2::camera;
use rb2_robot::ros2::rmw::KeyMapping;
use serde_json::json;

#[derive(Debug, Subcommand)]
pub enum RobotCommand {
    /// Day one on a real robot: connectivity, joint reading, limits, a slow home move, one
    /// camera frame saved as PNG.
    Check(CheckArgs),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Backend {
    /// Direct to the robot's controller over FCI (FR3 over v10, Panda over v5).
    Fci,
    /// franka_ros2 (Jazzy) over Zenoh.
    Ros2,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Mapping {
    /// rmw_zenoh (an `rmw_zenohd` router; type hashes and attachments on the wire).
    RmwZenoh,
    /// zenoh-bridge-ros2dds in front of a DDS graph (plain topic keys).
    Bridge,
}

#[derive(Debug, Args)]
pub struct CheckArgs {
    #[arg(long, value_enum)]
    pub backend: Backend,
    #[command(flatten)]
    pub link: RobotArgs,
    /// Where the camera frame is written (PNG, the camera's own size).
    #[arg(long, default_value = "robot-check.png")]
    pub frame: PathBuf,
    /// Read only: skip the home move (nothing is sent to the robot).
    #[arg(long)]
    pub no_move: bool,
}

/// How to reach the robot: `rb2 robot check` and `rb2 campaign run` on a real backend.
#[derive(Debug, Clone, Args)]
pub struct RobotArgs {
    /// FCI: the robot's address, HOST or HOST:PORT (the control box's FCI IP, port 1337).
    #[arg(long, value_name = "ADDRESS")]
    pub robot: Option<String>,
    /// FCI: run on a kernel without realtime scheduling (a simulator; never a real robot).
    #[arg(long)]
    pub no_realtime: bool,
    /// ROS 2: the Zenoh router's endpoint (repeatable), e.g. tcp/192.168.1.10:7447.
    #[arg(long = "connect", value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    #[arg(long, value_enum, default_value = "rmw-zenoh")]
    pub mapping: Mapping,
    /// The ROS_DOMAIN_ID of the robot's graph (rmw_zenoh only).
    #[arg(long, default_value_t = 0)]
    pub domain: u32,
    #[arg(long, default_value = "/joint_states")]
    pub joint_states: String,
    /// The joint trajectory controller's topic.
    #[arg(long, default_value = "/fr3_arm_controller/joint_trajectory")]
    pub command_topic: String,
    /// The camera's image topic (sensor_msgs/Image).
    #[arg(long)]
    pub camera: Option<String>,
    /// The share of each joint's rated speed a target may ask for, in (0, 1].
    #[arg(long, default_value_t = 0.25)]
    pub speed_fraction: f64,
    /// How long to wait for the robot, the first joint reading and camera frame (seconds).
    #[arg(long, default_value_t = 5.0)]
    pub wait_s: f64,
}

impl RobotArgs {
    fn wait(&self) -> anyhow::Result<Duration> {
        if !(self.wait_s.is_finite() && self.wait_s > 0.0 && self.wait_s <= 600.0) {
            bail!("--wait-s {} is not in (0, 600]", self.wait_s);
        }
        Ok(Duration::from_secs_f64(self.wait_s))
    }

    fn motion(&self) -> anyhow::Result<Motion> {
        let mut motion = Motion::default();
        motion.safety.speed_fraction = self.speed_fraction;
        motion.first_reading = self.wait()?;
        Ok(motion)
    }

    /// The FCI backend at `--robot`.
    pub fn fci(&self) -> anyhow::Result<FciBackend> {
        let Some(address) = self.robot.clone() else {
            bail!("the FCI backend needs --robot ADDRESS (the control box's FCI address)");
        };
        let mut cfg = FciConfig::new(address);
        cfg.realtime = !self.no_realtime;
        cfg.motion = self.motion()?;
        Ok(FciBackend::connect(cfg)?)
    }

    /// The ROS 2 backend through `--connect`, its frames resized to `observation`.
    pub fn ros2(&self, observation: (u32, u32)) -> anyhow::Result<Ros2Backend> {
        if self.connect.is_empty() {
            bail!("the ROS 2 backend needs --connect ENDPOINT (the rmw_zenohd or bridge router)");
        }
        let mut cfg = Ros2Config::fr3(self.connect.clone());
        cfg.mapping = match self.mapping {
            Mapping::RmwZenoh => KeyMapping::RmwZenoh {
                domain: self.domain,
            },
            Mapping::Bridge => KeyMapping::Bridge,
        };
        cfg.joint_states = self.joint_states.clone();
        cfg.command = self.command_topic.clone();
        cfg.camera = self.camera.clone();
        cfg.observation = observation;
        cfg.connect_timeout = self.wait()?;
        cfg.motion = self.motion()?;
        Ok(Ros2Backend::connect(cfg)?)
    }

    fn mapping_name(&self) -> String {
        match self.mapping {
            Mapping::RmwZenoh => format!("rmw_zenoh, domain {}", self.domain),
            Mapping::Bridge => "zenoh-bridge-ros2dds".to_string(),
        }
    }
}

/// Ctrl-C stops the robot where it is (the driver holds the measured position at its next
/// target); a second Ctrl-C leaves at once.
pub fn stop_on_ctrl_c<L: Link>(backend: &Driver<L>) -> anyhow::Result<()> {
    let halt = backend.halt_handle();
    ctrlc::set_handler(move || {
        if halt.swap(true, std::sync::atomic::Ordering::SeqCst) {
            std::process::exit(130);
        }
    })
    .context("installing the Ctrl-C handler")
}

fn fmt_q(q: &[f64; DOF]) -> String {
    let parts: Vec<String> = q.iter().map(|v| format!("{v:.3}")).collect();
    format!("[{}]", parts.join(", "))
}

pub fn run(cmd: RobotCommand, json_out: bool) -> anyhow::Result<()> {
    match cmd {
        RobotCommand::Check(args) => check(args, json_out),
    }
}

fn check(args: CheckArgs, json_out: bool) -> anyhow::Result<()> {
    let wait = args.link.wait()?;
    let mut report = Report {
        json: json_out,
        steps: serde_json::Map::new(),
    };
    let started = Instant::now();
    match args.backend {
        Backend::Fci => {
            if args.link.camera.is_some() {
                bail!(
                    "--camera is a ROS 2 image topic; an FCI lab's camera (a V4L2 device) is \
                     not built yet"
                );
            }
            let mut backend = args.link.fci().context("step connect")?;
            let version = format!("{:?}", backend.version());
            let address = args.link.robot.clone().unwrap_or_default();
            report.say(
                "connect",
                format!(
                    "{address} (FCI {version}, {:?}) in {} ms",
                    backend.motion().safety.arm,
                    started.elapsed().as_millis()
                ),
                json!({"robot": address, "fci_version": version,
                       "ms": started.elapsed().as_millis() as u64}),
            )?;
            steps(&mut backend, &args, wait, &mut report)?;
        }
        Backend::Ros2 => {
            let mut backend = args
                .link
                .ros2((DEFAULT_WIDTH, DEFAULT_HEIGHT))
                .context("step connect")?;
            let mapping = args.link.mapping_name();
            report.say(
                "connect",
                format!(
                    "{} ({mapping}) in {} ms",
                    args.link.connect.join(", "),
                    started.elapsed().as_millis()
                ),
                json!({"endpoints": args.link.connect, "mapping": mapping,
                       "ms": started.elapsed().as_millis() as u64}),
            )?;
            steps(&mut backend, &args, wait, &mut report)?;
            camera_step(&backend, &args, wait, &mut report)?;
            let (dropped, last) = backend.dropped();
            report.steps.insert(
                "dropped_samples".into(),
                json!({"count": dropped, "last": last}),
            );
            if !json_out && dropped > 0 {
                outln!(
                    "note: {dropped} sample(s) from the robot did not check out and were \
                     dropped; the last: {}",
                    last.unwrap_or_default()
                );
            }
        }
    }
    if json_out {
        super::print_json(&report.steps)?;
    }
    Ok(())
}

/// The steps' report: a line per step as it passes, or one JSON object at the end.
struct Report {
    json: bool,
    steps: serde_json::Map<String, serde_json::Value>,
}

impl Report {
    fn say(&mut self, step: &str, line: String, value: serde_json::Value) -> anyhow::Result<()> {
        if !self.json {
            outln!("ok  {step:<12} {line}");
        }
        self.steps.insert(step.to_string(), value);
        Ok(())
    }
}

/// Joints, limits and the home move: the same for every backend.
fn steps<L: Link>(
    backend: &mut Driver<L>,
    args: &CheckArgs,
    wait: Duration,
    report: &mut Report,
) -> anyhow::Result<()> {
    let source = backend.link().source_name();
    stop_on_ctrl_c(backend)?;
    let state = backend
        .wait_for_state(wait)
        .context("step joints: no joint reading")?;
    report.say(
        "joints",
        format!("{source}: q = {} rad", fmt_q(&state.positions)),
        json!({"source": source, "positions": state.positions,
               "velocities": state.velocities}),
    )?;

    let safety = backend.motion().safety.clone();
    safety.check_pose(&state.positions).context(
        "step limits: the robot stands outside the safe range; move it by hand (guiding mode) \
         before any policy runs",
    )?;
    let tcp = franka::fk_tcp(&state.positions).translation.vector;
    let hz = backend.motion().control_hz;
    let steps: Vec<f64> = (0..DOF).map(|j| safety.max_step(j, hz)).collect();
    report.say(
        "limits",
        format!(
            "every joint ≥ {} rad from its end stops; TCP at ({:.3}, {:.3}, {:.3}) m inside the \
             workspace box; targets move ≤ {:.4} rad per {hz} Hz period (joint 1)",
            safety.joint_margin_rad,
            tcp.x,
            tcp.y,
            tcp.z,
            steps.first().copied().unwrap_or(0.0)
        ),
        json!({"joint_margin_rad": safety.joint_margin_rad, "tcp_m": [tcp.x, tcp.y, tcp.z],
               "workspace_m": safety.workspace, "max_step_rad": steps, "control_hz": hz}),
    )?;

    if args.no_move {
        report.say(
            "home",
            "skipped (--no-move)".into(),
            json!({"moved": false}),
        )?;
    } else {
        let t = Instant::now();
        backend
            .move_to(&franka::HOME)
            .context("step home: the slow move to the ready pose")?;
        let now = backend.wait_for_state(wait).context("step home")?;
        let (_, off) = rb2_franka::Safety::farthest_joint(&now.positions, &franka::HOME);
        report.say(
            "home",
            format!(
                "at the ready pose in {:.1} s (largest joint error {off:.4} rad)",
                t.elapsed().as_secs_f64()
            ),
            json!({"moved": true, "seconds": t.elapsed().as_secs_f64(), "max_error_rad": off}),
        )?;
    }

    Ok(())
}

/// One camera frame saved as PNG (ROS 2: the configured image topic).
fn camera_step(
    backend: &Ros2Backend,
    args: &CheckArgs,
    wait: Duration,
    report: &mut Report,
) -> anyhow::Result<()> {
    match &args.link.camera {
        None => report.say(
            "camera",
            "skipped (no --camera topic)".into(),
            serde_json::Value::Null,
        )?,
        Some(topic) => {
            let until = Instant::now() + wait;
            let image = loop {
                match backend.latest_image() {
                    Ok(image) => break image,
                    Err(BackendError::NoReading { .. }) if Instant::now() < until => {
                        std::thread::sleep(Duration::from_millis(20));
                    }
                    Err(e) => return Err(e).context("step camera"),
                }
            };
            let full =
                camera::observation(&image, image.width, image.height).context("step camera")?;
            let png = full.to_png().context("step camera: PNG")?;
            std::fs::write(&args.frame, png)
                .with_context(|| format!("step camera: writing {}", args.frame.display()))?;
            report.say(
                "camera",
                format!(
                    "{topic}: {}×{} {} → {} (policies see it at {DEFAULT_WIDTH}×{DEFAULT_HEIGHT})",
                    image.width,
                    image.height,
                    image.encoding,
                    args.frame.display()
                ),
                json!({"topic": topic, "width": image.width, "height": image.height,
                       "encoding": image.encoding, "png": args.frame}),
            )?;
        }
    }
    Ok(())
}
