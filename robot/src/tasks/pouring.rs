//! Pouring (RB2): 50 g of almonds from a cup held in the gripper into a target cup.
//!
//! The source cup is gripped by its far wall with the hand pointing down, so it hangs upright
//! from the start pose; pouring tips its top towards the robot, about the near rim (the
//! "lip"), which keeps the wrist on the robot's side of the target cup. The target cup (one
//! of the 15 parametric cups) stands on the table at the instance position. Metric: mass of
//! almonds inside the target cup / mass that started in the source cup.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::RigidBodyHandle;
use rb2_protocol::task::{Task, TaskInstance};

use super::families::{self, Container};
use super::granular::{self, ALMOND_COUNT, ALMONDS};
use super::{metrics, scene_error, shapes};
use crate::error::RobotError;
use crate::profile::LabProfile;
use crate::scene::{PrivilegedState, TaskScene};
use crate::sim::{Colour, SimArm, World};

/// How far below the rim the fingers hold the source cup's wall (m).
pub const GRIP_BELOW_RIM: f64 = 0.015;

/// The source cup's frame relative to the TCP (see the module doc): cup x points towards the
/// robot (so the pouring lip is at +x), cup z up; the TCP sits on the far wall.
pub fn cup_in_tcp() -> Isometry3<f64> {
    let c = families::source_cup();
    let tcp_x_world = super::tcp_down() * Vector3::x();
    // Cup z = −TCP z; cup x = −world x at the start pose, i.e. ∓TCP x.
    let rot = if tcp_x_world.x > 0.0 {
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI)
    } else {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    };
    let tcp_in_cup = Isometry3::from_parts(
        Translation3::new(
            -(c.inner_radius + c.wall / 2.0),
            0.0,
            c.outer_height() - GRIP_BELOW_RIM,
        ),
        rot,
    );
    tcp_in_cup.inverse()
}

/// The pouring lip in the source cup's frame: the top of the near wall.
pub fn lip_in_cup() -> Point3<f64> {
    let c = families::source_cup();
    Point3::new(c.inner_radius + c.wall, 0.0, c.outer_height())
}

pub struct Pouring {
    target: Container,
    target_pose: Isometry3<f64>,
    target_body: RigidBodyHandle,
    almonds: Vec<RigidBodyHandle>,
    initial_mass: f64,
}

impl Pouring {
    pub fn target(&self) -> &Container {
        &self.target
    }
}

impl TaskScene for Pouring {
    fn build(
        world: &mut World,
        arm: &SimArm,
        instance: &TaskInstance,
        profile: &LabProfile,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, RobotError> {
        let target = families::cup(instance.object.shape)
            .map_err(|e| scene_error(Task::Pouring, e.to_string()))?;
        world.add_table(profile);
        let target_pose = super::placement(instance);
        let (target_body, _) = super::add_fixed_object(
            world,
            &target_pose,
            shapes::container(&target),
            0.5 * profile.object_friction_scale,
            Colour([0.2, 0.45, 0.8]),
        );
        let source = families::source_cup();
        let in_tcp = cup_in_tcp();
        super::attach_tool(
            world,
            arm,
            &in_tcp,
            shapes::container(&source),
            900.0 * profile.object_mass_scale,
            0.5 * profile.object_friction_scale,
            Colour([0.85, 0.3, 0.25]),
        );
        let cup_pose = super::tool_pose(world, arm, &in_tcp);
        let local = granular::lattice_fill(
            &ALMONDS.grain,
            ALMOND_COUNT,
            source.floor,
            source.height,
            &|z| source.radius_at(z),
            rng,
        );
        if local.len() < ALMOND_COUNT {
            return Err(scene_error(
                Task::Pouring,
                format!("source cup holds only {} almonds", local.len()),
            ));
        }
        let positions: Vec<[f64; 3]> = local
            .iter()
            .map(|p| {
                let w = cup_pose.transform_point(&Point3::new(p[0], p[1], p[2]));
                [w.x, w.y, w.z]
            })
            .collect();
        let almonds = super::spawn_grains(
            world,
            &ALMONDS,
            &positions,
            profile,
            Colour([0.62, 0.42, 0.25]),
            rng,
        );
        let initial_mass = super::grain_states(world, &almonds)
            .iter()
            .map(|g| g.mass)
            .sum();
        Ok(Pouring {
            target,
            target_pose,
            target_body,
            almonds,
            initial_mass,
        })
    }

    fn metric(&self, world: &World) -> f64 {
        metrics::poured_fraction(
            &self.target_pose,
            &self.target,
            &super::grain_states(world, &self.almonds),
            self.initial_mass,
            0.5 * ALMONDS.grain.extent(),
        )
    }

    fn privileged(&self, world: &World) -> PrivilegedState {
        let grains = super::grain_states(world, &self.almonds);
        let poured = metrics::poured_fraction(
            &self.target_pose,
            &self.target,
            &grains,
            self.initial_mass,
            0.5 * ALMONDS.grain.extent(),
        );
        PrivilegedState {
            poses: vec![(
                "target_cup".into(),
                super::body_pose(world, self.target_body),
            )],
            values: vec![
                ("target_rim_height".into(), self.target.outer_height()),
                ("target_radius".into(), self.target.inner_radius),
                ("poured_mass_kg".into(), poured * self.initial_mass),
                ("initial_mass_kg".into(), self.initial_mass),
            ],
        }
    }
}
