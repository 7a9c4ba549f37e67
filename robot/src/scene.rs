//! The seam between the robot core and the four task scenes.
//!
//! The core (world, arm, controller, renderer, environment) knows nothing about cups, spoons,
//! zippers or shape sorters; a task scene knows nothing about control rates or observations.
//! A [`TaskScene`] populates a [`World`] around a built [`SimArm`] for one protocol instance,
//! runs any per-step task physics (zipper slip, force limits), reads the task metric off the
//! physical state, and exposes privileged state for the scripted experts.

use nalgebra::Isometry3;
use rand_chacha::ChaCha8Rng;
use rb2_protocol::task::TaskInstance;

use crate::error::RobotError;
use crate::profile::LabProfile;
use crate::sim::{SimArm, World};

/// Ground-truth state a scripted expert may use (never part of a policy's observation).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PrivilegedState {
    /// Named object poses in the robot base frame, e.g. `("target_cup", pose)`.
    pub poses: Vec<(String, Isometry3<f64>)>,
    /// Named task scalars, e.g. `("zipper_progress", 0.4)` or `("poured_mass_kg", 0.02)`.
    pub values: Vec<(String, f64)>,
}

impl PrivilegedState {
    /// The pose named `name`, if present.
    pub fn pose(&self, name: &str) -> Option<&Isometry3<f64>> {
        self.poses.iter().find(|(n, _)| n == name).map(|(_, p)| p)
    }

    /// The value named `name`, if present.
    pub fn value(&self, name: &str) -> Option<f64> {
        self.values.iter().find(|(n, _)| n == name).map(|(_, v)| *v)
    }
}

/// One task's physical scene for one instance.
pub trait TaskScene: Send {
    /// Populates the world for this instance (table, objects, held object attached to the
    /// arm's hand). The arm is already built at its home pose.
    fn build(
        world: &mut World,
        arm: &SimArm,
        instance: &TaskInstance,
        profile: &LabProfile,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, RobotError>
    where
        Self: Sized;

    /// Called before every physics step (e.g. zipper slip logic, force limits).
    fn pre_step(&mut self, _world: &mut World, _arm: &SimArm) {}

    /// The task metric in [0, 1] from the current physical state.
    fn metric(&self, world: &World) -> f64;

    /// Privileged state for scripted experts (object poses etc.).
    fn privileged(&self, world: &World) -> PrivilegedState;
}

/// Builds a boxed scene; the signature of `tasks::build_scene` and of test scenes.
pub type SceneFactory = fn(
    &mut World,
    &SimArm,
    &TaskInstance,
    &LabProfile,
    &mut ChaCha8Rng,
) -> Result<Box<dyn TaskScene>, RobotError>;

/// The smallest scene: a table and nothing else; metric 0. For core tests and for looking at
/// the arm alone.
pub struct EmptyTable;

impl TaskScene for EmptyTable {
    fn build(
        world: &mut World,
        _arm: &SimArm,
        _instance: &TaskInstance,
        profile: &LabProfile,
        _rng: &mut ChaCha8Rng,
    ) -> Result<Self, RobotError> {
        world.add_table(profile);
        Ok(EmptyTable)
    }

    fn metric(&self, _world: &World) -> f64 {
        0.0
    }

    fn privileged(&self, _world: &World) -> PrivilegedState {
        PrivilegedState::default()
    }
}

/// [`SceneFactory`] for [`EmptyTable`].
pub fn empty_table(
    world: &mut World,
    arm: &SimArm,
    instance: &TaskInstance,
    profile: &LabProfile,
    rng: &mut ChaCha8Rng,
) -> Result<Box<dyn TaskScene>, RobotError> {
    Ok(Box::new(EmptyTable::build(
        world, arm, instance, profile, rng,
    )?))
}
