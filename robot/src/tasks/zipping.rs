//! Zipping (RB2): unzip a lunchbox by pulling its zipper pull along the zip's curved track.
//!
//! The lunchbox (one of nine parametric boxes) stands clamped on the table at the instance
//! pose; the zip runs along its top edge, round a corner, and along the next side
//! (`families::ZipTrack`). The slider is the constrained 1-DoF model of `tasks::zipper`: the
//! fingers hold the pull's tab through a stiff grip that slips above a force limit, the
//! teeth resist with a force that grows with the contents' weight, and the grip's reaction
//! acts on the hand. The pull is in the gripper when the TCP is at the tab (the tab is
//! captured when the TCP comes within [`CAPTURE_RADIUS`] of it, so an episode that starts at
//! the home pose begins by reaching for it). Metric: fraction of the track unzipped;
//! success at ≥ 0.5.

use nalgebra::{Isometry3, Point3, Vector3};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;
use rb2_protocol::task::{Task, TaskInstance};

use super::families::{self, Lunchbox};
use super::zipper::{ZipParams, Zipper};
use super::{scene_error, shapes};
use crate::error::RobotError;
use crate::profile::LabProfile;
use crate::scene::{PrivilegedState, TaskScene};
use crate::sim::convert::{pose_to_rapier, vec_to_rapier};
use crate::sim::{Colour, SimArm, World};

/// Height of the pull's tab above the track (where the fingers hold it), m.
pub const TAB_HEIGHT: f64 = 0.015;
/// Distance at which the fingers close on the tab, m (the grip spring must be well under the
/// slip force when they do).
pub const CAPTURE_RADIUS: f64 = 0.005;
/// Grip force above which the tab slips out of the fingers, N.
pub const SLIP_FORCE: f64 = 20.0;

pub struct Zipping {
    lunchbox: Lunchbox,
    box_body: RigidBodyHandle,
    zipper: Zipper,
    engaged: bool,
    pull_body: RigidBodyHandle,
    hand: RigidBodyHandle,
    applied: Vector3<f64>,
}

impl Zipping {
    /// World position of the pull's tab.
    pub fn tab(&self) -> Point3<f64> {
        self.zipper.pull_position() + Vector3::new(0.0, 0.0, TAB_HEIGHT)
    }

    pub fn zipper(&self) -> &Zipper {
        &self.zipper
    }

    /// Whether the fingers hold the tab now.
    pub fn holding(&self) -> bool {
        self.engaged && self.zipper.held
    }
}

/// The zip's parameters for a lunchbox under a profile.
pub fn zip_params(b: &Lunchbox, profile: &LabProfile) -> ZipParams {
    ZipParams {
        grip_stiffness: 2000.0,
        slip_force: SLIP_FORCE,
        base_resistance: 2.5,
        load_factor: 0.6,
        contents_mass: b.contents_mass * profile.object_mass_scale,
        track_friction: b.track_friction * profile.object_friction_scale,
    }
}

impl TaskScene for Zipping {
    fn build(
        world: &mut World,
        arm: &SimArm,
        instance: &TaskInstance,
        profile: &LabProfile,
        _rng: &mut ChaCha8Rng,
    ) -> Result<Self, RobotError> {
        let lunchbox = families::lunchbox(instance.object.shape)
            .map_err(|e| scene_error(Task::Zipping, e.to_string()))?;
        world.add_table(profile);
        let pose = super::placement(instance);
        let (box_body, _) = super::add_fixed_object(
            world,
            &pose,
            shapes::lunchbox(&lunchbox),
            0.5 * profile.object_friction_scale,
            Colour([0.25, 0.6, 0.35]),
        );
        let zipper = Zipper::new(lunchbox.track(), pose, zip_params(&lunchbox, profile));
        let tab = zipper.pull_position() + Vector3::new(0.0, 0.0, TAB_HEIGHT / 2.0);
        let pull_body =
            world
                .physics
                .insert_body(
                    RigidBodyBuilder::kinematic_position_based().pose(pose_to_rapier(
                        &Isometry3::from_parts(tab.into(), pose.rotation),
                    )),
                );
        let c = world.physics.insert_collider(
            ColliderBuilder::cuboid(0.008, 0.004, (TAB_HEIGHT / 2.0) as f32)
                .collision_groups(super::visual_groups()),
            Some(pull_body),
        );
        world.paint(c, Colour([0.9, 0.85, 0.2]));
        let mut scene = Zipping {
            lunchbox,
            box_body,
            zipper,
            engaged: false,
            pull_body,
            hand: arm.hand(),
            applied: Vector3::zeros(),
        };
        scene.try_capture(arm.tcp_pose(world).translation.vector.into());
        Ok(scene)
    }

    fn pre_step(&mut self, world: &mut World, arm: &SimArm) {
        let tcp: Point3<f64> = arm.tcp_pose(world).translation.vector.into();
        self.try_capture(tcp);
        let force = if self.engaged {
            self.zipper
                .update(&(tcp - Vector3::new(0.0, 0.0, TAB_HEIGHT)))
        } else {
            Vector3::zeros()
        };
        // User forces persist in rapier: apply only the change, so other forces stay intact.
        if let Some(hand) = world.physics.bodies.get_mut(self.hand) {
            let delta = force - self.applied;
            if delta.norm() > 0.0 {
                hand.add_force_at_point(vec_to_rapier(&delta), vec_to_rapier(&tcp.coords), true);
            }
        }
        self.applied = force;
        let tab = self.zipper.pull_position() + Vector3::new(0.0, 0.0, TAB_HEIGHT / 2.0);
        let yaw = self.zipper.tangent().y.atan2(self.zipper.tangent().x);
        let pose = Isometry3::new(tab.coords, Vector3::z() * yaw);
        if let Some(pull) = world.physics.bodies.get_mut(self.pull_body) {
            pull.set_next_kinematic_position(pose_to_rapier(&pose));
        }
    }

    fn metric(&self, _world: &World) -> f64 {
        self.zipper.fraction()
    }

    fn privileged(&self, world: &World) -> PrivilegedState {
        let track = self.lunchbox.track();
        PrivilegedState {
            poses: vec![
                ("lunchbox".into(), super::body_pose(world, self.box_body)),
                (
                    "pull".into(),
                    Isometry3::new(self.tab().coords, Vector3::zeros()),
                ),
            ],
            values: vec![
                ("zipper_progress".into(), self.zipper.fraction()),
                ("track_length".into(), track.length()),
                ("holding".into(), f64::from(u8::from(self.holding()))),
                ("grip_force".into(), self.zipper.last_force.norm()),
            ],
        }
    }
}

impl Zipping {
    fn try_capture(&mut self, tcp: Point3<f64>) {
        if !self.engaged && self.zipper.held && (tcp - self.tab()).norm() <= CAPTURE_RADIUS {
            self.engaged = true;
        }
    }
}
