//! Turning 30 Hz joint targets into a smooth high-rate setpoint stream.
//!
//! Policies act at 30 Hz (DESIGN §9) but a joint controller runs at 240 Hz in simulation and
//! 1 kHz on a real Franka, whose controller rejects setpoint jumps. Both backends therefore
//! feed their PD loop through the same interpolator: a linear ramp from the previous setpoint
//! to the new target over one control period, slew-limited to the joint velocity limits, with
//! the ramp's velocity as the feed-forward term.

use crate::franka::{DOF, DQ_MAX};

/// Linear, velocity-limited interpolation of control-rate targets at a higher tick rate.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetInterpolator {
    from: [f64; DOF],
    to: [f64; DOF],
    current: [f64; DOF],
    velocity: [f64; DOF],
    ticks_per_period: u32,
    tick: u32,
    tick_dt: f64,
    velocity_limit: [f64; DOF],
}

impl TargetInterpolator {
    /// An interpolator resting at `start`, ticking `ticks_per_period` times per control
    /// period of `period_s` seconds, limited to the Franka velocity limits.
    pub fn new(start: [f64; DOF], ticks_per_period: u32, period_s: f64) -> TargetInterpolator {
        let ticks = ticks_per_period.max(1);
        TargetInterpolator {
            from: start,
            to: start,
            current: start,
            velocity: [0.0; DOF],
            ticks_per_period: ticks,
            tick: ticks,
            tick_dt: period_s.max(1e-6) / f64::from(ticks),
            velocity_limit: DQ_MAX,
        }
    }

    /// Replaces the velocity limits (rad/s), e.g. a real backend's tighter safety limits.
    pub fn with_velocity_limit(mut self, limit: [f64; DOF]) -> TargetInterpolator {
        self.velocity_limit = limit.map(|v| v.abs().max(1e-6));
        self
    }

    /// Starts a new control period ramping from the current setpoint to `target`.
    pub fn set_target(&mut self, target: [f64; DOF]) {
        self.from = self.current;
        self.to = target;
        self.tick = 0;
    }

    /// Jumps to `q` and stops (after a reset or a teleport).
    pub fn reset(&mut self, q: [f64; DOF]) {
        self.from = q;
        self.to = q;
        self.current = q;
        self.velocity = [0.0; DOF];
        self.tick = self.ticks_per_period;
    }

    /// Advances one tick; returns the setpoint and its velocity for this tick.
    pub fn tick(&mut self) -> ([f64; DOF], [f64; DOF]) {
        self.tick = self.tick.saturating_add(1);
        let s = (f64::from(self.tick) / f64::from(self.ticks_per_period)).min(1.0);
        for i in 0..DOF {
            let desired = self.from[i] + (self.to[i] - self.from[i]) * s;
            let max_step = self.velocity_limit[i] * self.tick_dt;
            let step = (desired - self.current[i]).clamp(-max_step, max_step);
            self.current[i] += step;
            self.velocity[i] = step / self.tick_dt;
        }
        (self.current, self.velocity)
    }

    /// The latest setpoint.
    pub fn setpoint(&self) -> [f64; DOF] {
        self.current
    }

    /// The target of the current control period.
    pub fn target(&self) -> [f64; DOF] {
        self.to
    }

    /// Ticks per control period.
    pub fn ticks_per_period(&self) -> u32 {
        self.ticks_per_period
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reaches_the_target_exactly_at_the_end_of_the_period() {
        // A real backend: 1 kHz loop, 30 Hz targets → 33 ticks per period.
        let mut it = TargetInterpolator::new([0.0; DOF], 33, 1.0 / 30.0);
        let target = [0.01, -0.02, 0.03, -0.01, 0.02, 0.0, -0.03];
        it.set_target(target);
        let mut prev = [0.0; DOF];
        for k in 0..33 {
            let (sp, vel) = it.tick();
            for i in 0..DOF {
                // Monotone ramp towards the target, never overshooting.
                assert!((sp[i] - prev[i]) * target[i] >= 0.0);
                assert!(sp[i].abs() <= target[i].abs() + 1e-15);
                assert!(vel[i].abs() <= DQ_MAX[i] + 1e-9);
            }
            if k < 32 {
                assert_ne!(sp, target);
            }
            prev = sp;
        }
        for i in 0..DOF {
            assert!((prev[i] - target[i]).abs() < 1e-12);
        }
        // After the period the setpoint holds still.
        let (sp, vel) = it.tick();
        assert_eq!(sp, prev);
        assert!(vel.iter().all(|v| v.abs() < 1e-9));
    }

    #[test]
    fn large_jumps_are_slew_limited_to_the_velocity_limits() {
        let mut it = TargetInterpolator::new([0.0; DOF], 8, 1.0 / 30.0);
        it.set_target([1.0; DOF]);
        let dt = 1.0 / 240.0;
        let mut last = [0.0; DOF];
        for _ in 0..8 {
            let (sp, vel) = it.tick();
            for i in 0..DOF {
                assert!((sp[i] - last[i]) <= DQ_MAX[i] * dt + 1e-12);
                assert!((vel[i] - DQ_MAX[i]).abs() < 1e-9);
            }
            last = sp;
        }
        // One period moved each joint by exactly its limit × period.
        for i in 0..DOF {
            assert!((last[i] - DQ_MAX[i] / 30.0).abs() < 1e-9);
        }
        // It keeps converging in the following periods.
        for _ in 0..200 {
            it.tick();
        }
        assert!(it.setpoint().iter().all(|&v| (v - 1.0).abs() < 1e-9));
    }

    #[test]
    fn a_new_target_mid_period_ramps_from_the_current_setpoint() {
        let mut it = TargetInterpolator::new([0.0; DOF], 8, 1.0 / 30.0);
        it.set_target([0.02; DOF]);
        for _ in 0..4 {
            it.tick();
        }
        let mid = it.setpoint();
        assert!((mid[0] - 0.01).abs() < 1e-12);
        it.set_target([0.0; DOF]);
        let (sp, _) = it.tick();
        assert!(sp[0] < mid[0] && sp[0] > 0.0);
        it.reset([0.5; DOF]);
        assert_eq!(it.tick().0, [0.5; DOF]);
    }
}
