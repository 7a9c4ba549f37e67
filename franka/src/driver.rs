//! The control discipline every real-robot backend shares, written once over a [`Link`]
//! (how one backend reads the joints and sends a target): each target checked by
//! [`Safety`], sent, and paced to the control period; a slow move to a pose for `reset`;
//! and a stop — the measured position sent as the last target, so the robot holds there,
//! and nothing more until the next `reset` — on an unsafe target, a joint reading older than
//! `state_timeout`, a period overrun by more than a period, a halt (the binary's Ctrl-C
//! handler sets [`Driver::halt_handle`]), and when the driver is dropped. A driver that never
//! commanded the robot sends nothing when it stops.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use rb2_protocol::task::TaskInstance;
use rb2_robot::backend::{JointState as Reading, RobotBackend};
use rb2_robot::error::RobotError;
use rb2_robot::franka::DOF;
use rb2_robot::render::Image;
use rb2_robot::scene::PrivilegedState;

use crate::error::BackendError;
use crate::safety::Safety;

/// How one backend talks to its robot.
pub trait Link {
    /// What the joint readings come from, for messages (`/joint_states`, `FCI robot state`).
    fn source_name(&self) -> String;
    /// The latest joint reading and when it arrived (`None` before the first).
    fn reading(&self) -> Result<Option<(Instant, Reading)>, BackendError>;
    /// Hands one target to the robot (already checked).
    fn send(&mut self, target: &[f64; DOF]) -> Result<(), BackendError>;
    /// Called once before the targets of a move or an episode start (`reset`).
    fn begin(&mut self) -> Result<(), BackendError> {
        Ok(())
    }
    /// The latest camera frame as the policy's observation (the link's configured size).
    fn frame(&self) -> Result<Image, BackendError> {
        Err(BackendError::NoCamera)
    }
}

/// The settings of the control discipline.
#[derive(Debug, Clone)]
pub struct Motion {
    pub control_hz: u32,
    /// A joint reading older than this means the link or the driver is gone.
    pub state_timeout: Duration,
    /// How long a move's first reading may take to arrive.
    pub first_reading: Duration,
    /// A slow move must reach its pose within this time...
    pub home_timeout: Duration,
    /// ...to within this distance on every joint (rad).
    pub home_tolerance_rad: f64,
    pub safety: Safety,
}

impl Default for Motion {
    /// 30 Hz (RB2's control rate), readings at most 250 ms old, 30 s to reach a pose within
    /// 0.01 rad, and [`Safety::default`].
    fn default() -> Self {
        Motion {
            control_hz: 30,
            state_timeout: Duration::from_millis(250),
            first_reading: Duration::from_secs(5),
            home_timeout: Duration::from_secs(30),
            home_tolerance_rad: 0.01,
            safety: Safety::default(),
        }
    }
}

impl Motion {
    pub fn validate(&self) -> Result<(), BackendError> {
        self.safety.validate()?;
        if self.control_hz == 0 || self.control_hz > 1000 {
            return Err(BackendError::Settings(format!(
                "control rate {} Hz is not in 1..=1000",
                self.control_hz
            )));
        }
        Ok(())
    }
}

/// A robot driven through `L` with the shared control discipline.
pub struct Driver<L: Link> {
    link: L,
    motion: Motion,
    /// The last target sent (the next one's step is measured from it).
    last_target: Option<[f64; DOF]>,
    next_tick: Option<Instant>,
    stopped: Option<String>,
    halt: Arc<AtomicBool>,
}

impl<L: Link> Driver<L> {
    pub fn new(link: L, motion: Motion) -> Result<Driver<L>, BackendError> {
        motion.validate()?;
        Ok(Driver {
            link,
            motion,
            last_target: None,
            next_tick: None,
            stopped: None,
            halt: Arc::new(AtomicBool::new(false)),
        })
    }

    /// Setting this flag (from a signal handler, another thread) stops the driver at its next
    /// target, holding the measured position; it stays set, so nothing moves again.
    pub fn halt_handle(&self) -> Arc<AtomicBool> {
        self.halt.clone()
    }

    pub fn link(&self) -> &L {
        &self.link
    }

    pub fn motion(&self) -> &Motion {
        &self.motion
    }

    /// The latest reading, if it is at most `state_timeout` old.
    pub fn fresh_state(&self) -> Result<Reading, BackendError> {
        let Some((at, r)) = self.link.reading()? else {
            return Err(BackendError::NoReading {
                source_name: self.link.source_name(),
            });
        };
        let age = at.elapsed();
        if age > self.motion.state_timeout {
            return Err(BackendError::Stale {
                source_name: self.link.source_name(),
                age_ms: age.as_millis(),
                limit_ms: self.motion.state_timeout.as_millis(),
            });
        }
        Ok(r)
    }

    /// Waits up to `timeout` for a fresh joint reading.
    pub fn wait_for_state(&self, timeout: Duration) -> Result<Reading, BackendError> {
        let until = Instant::now() + timeout;
        loop {
            match self.fresh_state() {
                Ok(r) => return Ok(r),
                Err(e) if Instant::now() >= until => return Err(e),
                Err(_) => std::thread::sleep(Duration::from_millis(5)),
            }
        }
    }

    fn period(&self) -> Duration {
        Duration::from_secs_f64(1.0 / f64::from(self.motion.control_hz))
    }

    fn send(&mut self, target: &[f64; DOF]) -> Result<(), BackendError> {
        self.link.send(target)?;
        self.last_target = Some(*target);
        Ok(())
    }

    /// Stops: if this driver has sent targets, the measured position becomes the last one;
    /// nothing more is sent until `reset`.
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

    fn fail(&mut self, e: BackendError) -> BackendError {
        self.stop(&e.to_string());
        e
    }

    /// One control period's target, checked, sent, then paced to the period.
    pub fn track(&mut self, target: &[f64; DOF]) -> Result<(), BackendError> {
        if self.halt.load(Ordering::SeqCst) {
            return Err(self.fail(BackendError::Halted));
        }
        if let Some(why) = &self.stopped {
            return Err(BackendError::Stopped(why.clone()));
        }
        let measured = self.fresh_state().map_err(|e| self.fail(e))?;
        let from = self.last_target.unwrap_or(measured.positions);
        if let Err(e) = self
            .motion
            .safety
            .check(target, &from, self.motion.control_hz)
        {
            return Err(self.fail(e.into()));
        }
        self.send(target).map_err(|e| self.fail(e))?;
        self.pace()
    }

    /// Sleeps to the end of this control period; a period overrun by more than a whole
    /// period stops the driver.
    fn pace(&mut self) -> Result<(), BackendError> {
        let period = self.period();
        let now = Instant::now();
        let tick = self.next_tick.map_or(now + period, |t| t + period);
        if now > tick + period {
            let late = now - tick;
            return Err(self.fail(BackendError::Deadline {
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
    pub fn move_to(&mut self, goal: &[f64; DOF]) -> Result<(), BackendError> {
        if self.halt.load(Ordering::SeqCst) {
            return Err(BackendError::Halted);
        }
        self.motion.safety.check_pose(goal)?;
        let start =
            self.wait_for_state(self.motion.state_timeout.max(self.motion.first_reading))?;
        self.motion
            .safety
            .check_pose(&start.positions)
            .map_err(|e| {
                BackendError::Settings(format!(
                    "the robot stands outside the safe range, move it by hand first: {e}"
                ))
            })?;
        self.link.begin()?;
        // Only a reachable robot in a safe pose clears a stop.
        self.stopped = None;
        self.last_target = None;
        self.next_tick = None;
        let until = Instant::now() + self.motion.home_timeout;
        loop {
            let now = self.fresh_state().map_err(|e| self.fail(e))?;
            let off = Safety::farthest_joint(&now.positions, goal);
            if off.1 <= self.motion.home_tolerance_rad {
                self.next_tick = None;
                return Ok(());
            }
            if Instant::now() >= until {
                return Err(self.fail(BackendError::HomeTimeout(
                    self.motion.home_timeout,
                    off.0,
                    off.1,
                )));
            }
            let from = self.last_target.unwrap_or(now.positions);
            let next = self
                .motion
                .safety
                .toward(&from, goal, self.motion.control_hz);
            self.track(&next)?;
        }
    }
}

impl<L: Link> Drop for Driver<L> {
    fn drop(&mut self) {
        self.stop("the backend was closed");
    }
}

impl<L: Link> RobotBackend for Driver<L> {
    fn control_hz(&self) -> u32 {
        self.motion.control_hz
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
        Ok(self.link.frame()?)
    }

    fn metric(&self) -> Result<f64, RobotError> {
        Err(BackendError::MetricIsTheOperators.into())
    }

    fn privileged(&self) -> Option<PrivilegedState> {
        None
    }
}
