//! Insertion (RB2): push the block held in the gripper through its hole in a shape sorter.
//!
//! The sorter is a closed hollow box on the table at the instance pose (position and yaw);
//! its lid has one hole, the block's outline grown by the clearance, built exactly as convex
//! pieces (`shapes::lid_pieces`). The block is gripped at its top with the hand pointing
//! down; its outline only fits through the hole when the block's yaw matches the hole's
//! modulo the outline's symmetry. Success (binary) = the block's centre is inside the box,
//! below the lid, which it can only reach through the hole.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::{Pose, RigidBodyHandle};
use rb2_protocol::task::{Task, TaskInstance};

use super::families::{self, Block, Sorter};
use super::{metrics, scene_error, shapes};
use crate::error::RobotError;
use crate::profile::LabProfile;
use crate::scene::{PrivilegedState, TaskScene};
use crate::sim::{Colour, SimArm, World};

/// How much of the block's top the fingers hold (m).
pub const GRIP_DEPTH: f64 = 0.015;

/// The block's frame (centre, z up when the hand points down) relative to the TCP.
pub fn block_in_tcp(block: &Block) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.0, 0.0, block.height / 2.0 - GRIP_DEPTH),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    )
}

pub struct Insertion {
    block: Block,
    sorter: Sorter,
    sorter_pose: Isometry3<f64>,
    sorter_body: RigidBodyHandle,
    in_tcp: Isometry3<f64>,
    hand: RigidBodyHandle,
}

impl Insertion {
    pub fn block(&self) -> &Block {
        &self.block
    }

    fn block_pose(&self, world: &World) -> Isometry3<f64> {
        super::body_pose(world, self.hand) * super::tcp_in_hand() * self.in_tcp
    }
}

impl TaskScene for Insertion {
    fn build(
        world: &mut World,
        arm: &SimArm,
        instance: &TaskInstance,
        profile: &LabProfile,
        _rng: &mut ChaCha8Rng,
    ) -> Result<Self, RobotError> {
        let block = families::block(instance.object.shape)
            .map_err(|e| scene_error(Task::Insertion, e.to_string()))?;
        let sorter = families::sorter();
        world.add_table(profile);
        let sorter_pose = super::placement(instance);
        let (sorter_body, _) = super::add_fixed_object(
            world,
            &sorter_pose,
            shapes::sorter(&sorter, &block.hole_outline()),
            0.4 * profile.object_friction_scale,
            Colour([0.95, 0.75, 0.15]),
        );
        let shape = shapes::block(&block)
            .ok_or_else(|| scene_error(Task::Insertion, "degenerate block outline"))?;
        let in_tcp = block_in_tcp(&block);
        super::attach_tool(
            world,
            arm,
            &in_tcp,
            vec![(Pose::IDENTITY, shape)],
            600.0 * profile.object_mass_scale,
            0.4 * profile.object_friction_scale,
            Colour([0.8, 0.15, 0.2]),
        );
        Ok(Insertion {
            block,
            sorter,
            sorter_pose,
            sorter_body,
            in_tcp,
            hand: arm.hand(),
        })
    }

    fn metric(&self, world: &World) -> f64 {
        let c = self.block_pose(world).translation.vector;
        metrics::inserted(&self.sorter_pose, &self.sorter, [c.x, c.y, c.z])
    }

    fn privileged(&self, world: &World) -> PrivilegedState {
        let sorter = super::body_pose(world, self.sorter_body);
        let hole = sorter * Isometry3::translation(0.0, 0.0, self.sorter.height);
        PrivilegedState {
            poses: vec![
                ("sorter".into(), sorter),
                ("hole".into(), hole),
                ("block".into(), self.block_pose(world)),
            ],
            values: vec![
                ("block_symmetry".into(), f64::from(self.block.symmetry)),
                ("block_height".into(), self.block.height),
                ("lid_height".into(), self.sorter.height),
                ("lid_thickness".into(), self.sorter.lid),
                ("inserted".into(), self.metric(world)),
            ],
        }
    }
}
