//! Scooping (RB2): scoop granular material from a bowl with a spoon held in the gripper.
//!
//! The bowl (one of twelve parametric bowls) stands at the instance position, filled with
//! one of the four materials (`granular::SCOOPING`, by `ObjectSpec::material`); the scoop
//! (a rectangular pan with a back wall, side walls and a low front lip, on a handle,
//! `families::spoon`) is gripped by the handle's end with the hand pointing down, the pan
//! level and in front of the fingers. Metric: mass held in the pan once it is lifted clear
//! of the bowl / the pan's capacity of this material up to the rim of its walls (clamped to
//! 1, so a heaped scoop scores 1).

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::RigidBodyHandle;
use rb2_protocol::task::{Task, TaskInstance};

use super::families::{self, Container, Spoon};
use super::granular::{self, MAX_BOWL_GRAINS, Material};
use super::{metrics, scene_error, shapes};
use crate::error::RobotError;
use crate::profile::LabProfile;
use crate::scene::{PrivilegedState, TaskScene};
use crate::sim::{Colour, SimArm, World};

/// Fraction of the bowl's volume the material fills once settled (before the grain cap).
pub const FILL_FRACTION: f64 = 0.75;

/// The spoon's frame relative to the TCP: the fingers hold the far end of the handle; the
/// spoon's x points away from the robot at the start pose, z up.
pub fn spoon_in_tcp() -> Isometry3<f64> {
    let s = families::spoon();
    let tcp_x_world = super::tcp_down() * Vector3::x();
    // Spoon z = −TCP z; spoon x = +world x at the start pose.
    let rot = if tcp_x_world.x > 0.0 {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    } else {
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI)
    };
    let tcp_in_spoon =
        Isometry3::from_parts(Translation3::new(-s.handle, 0.0, s.depth + s.rise), rot);
    tcp_in_spoon.inverse()
}

/// The level capacity of the spoon's pan in `material`, kg.
pub fn capacity_mass(spoon: &Spoon, material: &Material, mass_scale: f64) -> f64 {
    material.grains_in(spoon.volume()) * material.grain_mass() * mass_scale
}

pub struct Scooping {
    bowl: Container,
    bowl_pose: Isometry3<f64>,
    bowl_body: RigidBodyHandle,
    spoon: Spoon,
    material: Material,
    grains: Vec<RigidBodyHandle>,
    capacity: f64,
    hand: RigidBodyHandle,
}

impl Scooping {
    fn spoon_pose(&self, world: &World) -> Isometry3<f64> {
        super::body_pose(world, self.hand) * super::tcp_in_hand() * spoon_in_tcp()
    }

    fn fraction(&self, world: &World) -> f64 {
        metrics::scooped_fraction(
            &self.spoon_pose(world),
            &self.spoon,
            &super::grain_states(world, &self.grains),
            self.capacity,
            self.bowl_pose.translation.vector.z + self.bowl.outer_height(),
            self.material.grain.extent(),
        )
    }

    /// Grains whose centres are in the pan right now (wherever the pan is).
    fn grains_in_pan(&self, world: &World) -> usize {
        let pan = self.spoon_pose(world);
        let heap = self.material.grain.extent();
        super::grain_states(world, &self.grains)
            .iter()
            .filter(|g| metrics::in_spoon(&pan, &self.spoon, g.position, heap))
            .count()
    }

    /// Grains whose centres are inside the bowl.
    fn grains_in_bowl(&self, world: &World) -> usize {
        super::grain_states(world, &self.grains)
            .iter()
            .filter(|g| {
                let p = self
                    .bowl_pose
                    .inverse_transform_point(&Point3::from(g.position));
                self.bowl.contains_local([p.x, p.y, p.z], 0.0)
            })
            .count()
    }

    pub fn material(&self) -> &Material {
        &self.material
    }
}

impl TaskScene for Scooping {
    fn build(
        world: &mut World,
        arm: &SimArm,
        instance: &TaskInstance,
        profile: &LabProfile,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, RobotError> {
        let bowl = families::bowl(instance.object.shape)
            .map_err(|e| scene_error(Task::Scooping, e.to_string()))?;
        let material = granular::scooping_material(instance.object.material)
            .map_err(|e| scene_error(Task::Scooping, e.to_string()))?;
        world.add_table(profile);
        let bowl_pose = super::placement(instance);
        let (bowl_body, _) = super::add_fixed_object(
            world,
            &bowl_pose,
            shapes::container(&bowl),
            0.5 * profile.object_friction_scale,
            Colour([0.9, 0.9, 0.85]),
        );
        // Grains are spawned on a loose lattice reaching above the rim and settle into the
        // bowl during the first second, before the spoon arrives. The lattice's pitch is a
        // grain's bounding sphere, so long grains (capsules) need a column several bowl
        // depths tall to spawn the full count (with 2.5 depths, bowls of 220 capsules got
        // 108–148).
        let count =
            (material.grains_in(FILL_FRACTION * bowl.volume()) as usize).min(MAX_BOWL_GRAINS);
        let local = granular::lattice_fill(
            &material.grain,
            count,
            bowl.floor,
            bowl.height * 6.0,
            &|z| bowl.radius_at(z.min(bowl.height)),
            rng,
        );
        let positions: Vec<[f64; 3]> = local
            .iter()
            .map(|p| {
                let w = bowl_pose.transform_point(&Point3::new(p[0], p[1], p[2]));
                [w.x, w.y, w.z]
            })
            .collect();
        let colour = match material.name {
            "lentils" => Colour([0.55, 0.35, 0.15]),
            "rice" => Colour([0.95, 0.93, 0.85]),
            "beans" => Colour([0.45, 0.1, 0.1]),
            _ => Colour([0.95, 0.8, 0.4]),
        };
        let grains = super::spawn_grains(world, &material, &positions, profile, colour, rng);
        let spoon = families::spoon();
        super::attach_tool(
            world,
            arm,
            &spoon_in_tcp(),
            shapes::spoon(&spoon),
            900.0 * profile.object_mass_scale,
            0.5 * profile.object_friction_scale,
            Colour([0.7, 0.72, 0.75]),
        );
        Ok(Scooping {
            capacity: capacity_mass(&spoon, &material, profile.object_mass_scale),
            bowl,
            bowl_pose,
            bowl_body,
            spoon,
            material,
            grains,
            hand: arm.hand(),
        })
    }

    fn metric(&self, world: &World) -> f64 {
        self.fraction(world)
    }

    fn privileged(&self, world: &World) -> PrivilegedState {
        PrivilegedState {
            poses: vec![
                ("bowl".into(), super::body_pose(world, self.bowl_body)),
                ("spoon".into(), self.spoon_pose(world)),
            ],
            values: vec![
                ("bowl_rim_height".into(), self.bowl.outer_height()),
                ("bowl_radius".into(), self.bowl.inner_radius),
                ("bowl_floor_radius".into(), self.bowl.floor_radius),
                ("grain_extent".into(), self.material.grain.extent()),
                ("grains".into(), self.grains.len() as f64),
                ("capacity_kg".into(), self.capacity),
                ("grains_in_pan".into(), self.grains_in_pan(world) as f64),
                ("grains_in_bowl".into(), self.grains_in_bowl(world) as f64),
                ("scooped_fraction".into(), self.fraction(world)),
            ],
        }
    }
}
