//! The four RB2 task scenes (DESIGN §8) and the parts they share.
//!
//! One module per task builds that task's rapier scene for one protocol instance and reads
//! its metric off the physical state; [`build_scene`] dispatches on the instance's task and is
//! the [`crate::scene::SceneFactory`] the environment uses. Shared pieces: `families` (shape
//! index → dimensions), `granular` (materials as grains), `shapes` (dimensions → colliders),
//! `metrics` (pure metric functions), `zipper` (the slider-on-a-curve model).
//!
//! Conventions (from `sim::world`): SI units, robot base frame = world frame, z up, table top
//! at z = 0. A held tool's colliders are attached directly to the arm's hand body, so it is
//! exactly rigid in the grip and the arm's gravity compensation sees its mass; tool colliders
//! are in [`TOOL_GROUP`], which does not collide with the arm. Lab profiles scale every task
//! object's friction and density ([`LabProfile::object_friction_scale`],
//! [`LabProfile::object_mass_scale`]).

pub mod families;
pub mod granular;
pub mod insertion;
pub mod metrics;
pub mod pouring;
pub mod scooping;
pub mod shapes;
pub mod zipper;
pub mod zipping;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;
use rb2_protocol::task::{Task, TaskInstance};

use crate::error::RobotError;
use crate::franka;
use crate::profile::LabProfile;
use crate::scene::TaskScene;
use crate::sim::convert::{pose_from_rapier, pose_to_rapier};
use crate::sim::world::ARM_GROUP;
use crate::sim::{Colour, SimArm, World};

/// Fixed task objects (cups, bowls, the lunchbox, the sorter).
pub const OBJECT_GROUP: Group = Group::GROUP_3;
/// Grains of granular material.
pub const GRAIN_GROUP: Group = Group::GROUP_4;
/// The tool held in the hand; never collides with the arm that holds it.
pub const TOOL_GROUP: Group = Group::GROUP_5;
/// Purely visual parts (the zipper pull): collide with nothing.
pub const VISUAL_GROUP: Group = Group::GROUP_6;

pub fn object_groups() -> InteractionGroups {
    InteractionGroups::new(OBJECT_GROUP, Group::ALL, InteractionTestMode::And)
}
pub fn grain_groups() -> InteractionGroups {
    InteractionGroups::new(GRAIN_GROUP, Group::ALL, InteractionTestMode::And)
}
pub fn tool_groups() -> InteractionGroups {
    InteractionGroups::new(TOOL_GROUP, !ARM_GROUP, InteractionTestMode::And)
}
pub fn visual_groups() -> InteractionGroups {
    InteractionGroups::new(VISUAL_GROUP, Group::NONE, InteractionTestMode::And)
}

/// Builds the scene of `instance.task` (the environment's [`crate::scene::SceneFactory`]).
pub fn build_scene(
    world: &mut World,
    arm: &SimArm,
    instance: &TaskInstance,
    profile: &LabProfile,
    rng: &mut ChaCha8Rng,
) -> Result<Box<dyn TaskScene>, RobotError> {
    Ok(match instance.task {
        Task::Pouring => Box::new(pouring::Pouring::build(world, arm, instance, profile, rng)?),
        Task::Scooping => Box::new(scooping::Scooping::build(
            world, arm, instance, profile, rng,
        )?),
        Task::Zipping => Box::new(zipping::Zipping::build(world, arm, instance, profile, rng)?),
        Task::Insertion => Box::new(insertion::Insertion::build(
            world, arm, instance, profile, rng,
        )?),
    })
}

/// The joint configuration a task's episode starts from: the Franka "ready" pose, outside
/// every workspace (DESIGN §8). Tools are attached relative to the TCP at this pose.
pub fn start_configuration(_task: Task) -> [f64; franka::DOF] {
    franka::HOME
}

/// A scene-building error for `task`.
pub fn scene_error(task: Task, reason: impl Into<String>) -> RobotError {
    RobotError::Scene {
        task: task.name().to_owned(),
        reason: reason.into(),
    }
}

/// The pose of an object placed on the table at the instance's position (z = 0, yaw).
pub fn placement(instance: &TaskInstance) -> Isometry3<f64> {
    let (x, y, yaw) = instance.position.metres();
    Isometry3::from_parts(
        Translation3::new(x, y, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
    )
}

/// TCP pose in the hand body's frame.
pub fn tcp_in_hand() -> Isometry3<f64> {
    Isometry3::translation(0.0, 0.0, franka::TCP_D)
}

/// The rotation of the TCP at the start configuration (pointing down).
pub fn tcp_down() -> UnitQuaternion<f64> {
    franka::fk_tcp(&franka::HOME).rotation
}

/// Adds a fixed body with `shapes` at `pose` (object group, profile-scaled friction).
pub fn add_fixed_object(
    world: &mut World,
    pose: &Isometry3<f64>,
    shapes: Vec<(Pose, SharedShape)>,
    friction: f64,
    colour: Colour,
) -> (RigidBodyHandle, Vec<ColliderHandle>) {
    let body = world
        .physics
        .insert_body(RigidBodyBuilder::fixed().pose(pose_to_rapier(pose)));
    let colliders = shapes
        .into_iter()
        .map(|(p, s)| {
            let c = ColliderBuilder::new(s)
                .position(p)
                .friction(friction as f32)
                .collision_groups(object_groups());
            let h = world.physics.insert_collider(c, Some(body));
            world.paint(h, colour);
            h
        })
        .collect();
    (body, colliders)
}

/// Attaches a tool's `shapes` (given in the tool frame) to the hand so that the tool frame
/// sits at `tool_in_tcp` relative to the TCP. Returns the collider handles.
pub fn attach_tool(
    world: &mut World,
    arm: &SimArm,
    tool_in_tcp: &Isometry3<f64>,
    shapes: Vec<(Pose, SharedShape)>,
    density: f64,
    friction: f64,
    colour: Colour,
) -> Vec<ColliderHandle> {
    let tool_in_hand = tcp_in_hand() * tool_in_tcp;
    shapes
        .into_iter()
        .map(|(p, s)| {
            let local = tool_in_hand * pose_from_rapier(&p);
            let c = ColliderBuilder::new(s)
                .position(pose_to_rapier(&local))
                .density(density as f32)
                .friction(friction as f32)
                .collision_groups(tool_groups());
            let h = world.physics.insert_collider(c, Some(arm.hand()));
            world.paint(h, colour);
            h
        })
        .collect()
}

/// World pose of a tool attached with [`attach_tool`].
pub fn tool_pose(world: &World, arm: &SimArm, tool_in_tcp: &Isometry3<f64>) -> Isometry3<f64> {
    arm.tcp_pose(world) * tool_in_tcp
}

/// World pose of a body.
pub fn body_pose(world: &World, body: RigidBodyHandle) -> Isometry3<f64> {
    world
        .physics
        .bodies
        .get(body)
        .map(|b| pose_from_rapier(b.position()))
        .unwrap_or_else(Isometry3::identity)
}

/// Positions and masses of grain bodies.
pub fn grain_states(world: &World, grains: &[RigidBodyHandle]) -> Vec<metrics::GrainState> {
    grains
        .iter()
        .filter_map(|&h| world.physics.bodies.get(h))
        .map(|b| {
            let t = b.translation();
            metrics::GrainState {
                position: [f64::from(t.x), f64::from(t.y), f64::from(t.z)],
                mass: f64::from(b.mass()),
            }
        })
        .collect()
}

/// Spawns grains of `material` at world `positions` (random orientation for capsules).
pub fn spawn_grains(
    world: &mut World,
    material: &granular::Material,
    positions: &[[f64; 3]],
    profile: &LabProfile,
    colour: Colour,
    rng: &mut ChaCha8Rng,
) -> Vec<RigidBodyHandle> {
    let density = material.density * profile.object_mass_scale;
    let friction = material.friction * profile.object_friction_scale;
    positions
        .iter()
        .map(|p| {
            let yaw = granular::unit(rng) * std::f64::consts::TAU;
            let tilt = granular::unit(rng) * std::f64::consts::PI;
            let rot = UnitQuaternion::from_euler_angles(tilt, 0.0, yaw);
            let pose = Isometry3::from_parts(Translation3::new(p[0], p[1], p[2]), rot);
            let body = world.physics.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(pose_to_rapier(&pose))
                    .linear_damping(0.05)
                    .angular_damping(material.rolling_resistance as f32),
            );
            let shape = match material.grain {
                granular::Grain::Ball { radius } => SharedShape::ball(radius as f32),
                granular::Grain::Capsule {
                    radius,
                    half_length,
                } => SharedShape::capsule_z(half_length as f32, radius as f32),
            };
            let c = ColliderBuilder::new(shape)
                .density(density as f32)
                .friction(friction as f32)
                .restitution(material.restitution as f32)
                .collision_groups(grain_groups());
            let h = world.physics.insert_collider(c, Some(body));
            world.paint(h, colour);
            body
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::SeedableRng;

    /// Mean horizontal distance from the column's axis of `count` grains of `material`
    /// dropped as a column onto the table, after `seconds` of settling.
    fn heap_spread(material: &granular::Material, count: usize, seconds: f64) -> f64 {
        let profile = LabProfile::lab_a();
        let mut world = World::new();
        world.add_table(&profile);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let column = granular::lattice_fill(&material.grain, count, 0.0, 1.0, &|_| 0.03, &mut rng);
        let at: Vec<[f64; 3]> = column.iter().map(|p| [0.5 + p[0], p[1], p[2]]).collect();
        let grains = spawn_grains(&mut world, material, &at, &profile, Colour::GREY, &mut rng);
        for _ in 0..(seconds / world.dt()) as usize {
            world.step().unwrap();
        }
        let states = grain_states(&world, &grains);
        states
            .iter()
            .map(|g| ((g.position[0] - 0.5).powi(2) + g.position[1].powi(2)).sqrt())
            .sum::<f64>()
            / states.len() as f64
    }

    #[test]
    fn rice_resists_rolling_and_heaps_where_lentils_spread() {
        let [lentils, rice, ..] = granular::SCOOPING;
        let (l, r) = (heap_spread(&lentils, 60, 1.5), heap_spread(&rice, 60, 1.5));
        assert!(r < 0.8 * l, "rice spreads {r:.3} m, lentils {l:.3} m");
    }
}
