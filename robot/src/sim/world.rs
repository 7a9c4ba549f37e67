//! The physics world: rapier's sets and pipeline, tuned for table-top manipulation.
//!
//! One place fixes the physical conventions every scene shares: SI units, the robot base frame
//! as the world frame (z up, table top at z = 0), gravity −9.81 m/s² along z, a 1/240 s step,
//! and `length_unit` at object scale (rapier's default of 1 m made hundreds of small grains
//! 45× slower here, DESIGN §9). It also keeps the colour of every collider for the renderer in
//! a side map, so `user_data` stays free for the task scenes.

use rapier3d::prelude::*;

use crate::error::RobotError;
use crate::profile::LabProfile;

/// Physics steps per second (the PD controller runs at this rate).
pub const PHYSICS_HZ: u32 = 240;
/// Typical object size, rapier's `length_unit` (m).
pub const LENGTH_UNIT: f32 = 0.02;

/// Velocity-solver iterations per step (rapier's default is 4). Two keep the arm's PD
/// tracking within its test bounds and every expert's success rate (measured on the full
/// training grids) while making grain-heavy scenes about a fifth faster.
pub const SOLVER_ITERATIONS: usize = 2;

/// Collision group of the arm's links and hand: they never collide with each other.
pub const ARM_GROUP: Group = Group::GROUP_1;
/// Collision group of the table.
pub const TABLE_GROUP: Group = Group::GROUP_2;

/// A linear RGB colour with channels in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Colour(pub [f32; 3]);

impl Colour {
    pub const GREY: Colour = Colour([0.6, 0.6, 0.6]);
    pub const ARM: Colour = Colour([0.92, 0.92, 0.94]);
    pub const DARK: Colour = Colour([0.15, 0.15, 0.17]);

    /// From f64 channels (as stored in a lab profile), clamped to [0, 4].
    pub fn from_f64(c: [f64; 3]) -> Colour {
        Colour(c.map(|v| v.clamp(0.0, 4.0) as f32))
    }
}

/// The simulated world: rapier state plus per-collider colours and the simulation clock.
pub struct World {
    /// All of rapier's state; scenes add bodies, colliders and joints here directly.
    pub physics: PhysicsWorld,
    /// Colour by collider index (with the handle, so a reused index is not mistaken).
    colours: Vec<Option<(ColliderHandle, Colour)>>,
    steps: u64,
    snapshot: Option<Box<QuerySnapshot>>,
}

/// Copies of the sets a query needs, refreshed outside the physics step.
struct QuerySnapshot {
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
}

impl Default for World {
    fn default() -> Self {
        World::new()
    }
}

impl World {
    /// An empty world at [`PHYSICS_HZ`] with gravity along −z.
    pub fn new() -> World {
        World::with_rate(PHYSICS_HZ)
    }

    /// An empty world stepped at `hz` (clamped to at least 240 Hz: slower steps make the
    /// explicit PD controller and small grains unstable).
    pub fn with_rate(hz: u32) -> World {
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::new(0.0, 0.0, -9.81);
        physics.integration_parameters.dt = 1.0 / hz.max(PHYSICS_HZ) as f32;
        physics.integration_parameters.length_unit = LENGTH_UNIT;
        physics.integration_parameters.num_solver_iterations = SOLVER_ITERATIONS;
        World {
            physics,
            colours: Vec::new(),
            steps: 0,
            snapshot: None,
        }
    }

    /// Physics step length (s).
    pub fn dt(&self) -> f64 {
        f64::from(self.physics.integration_parameters.dt)
    }

    /// Physics steps taken since creation.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Simulated time since creation (s).
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.dt()
    }

    /// Advances the physics by one step. Fails if rapier had to quarantine a body whose state
    /// became non-finite, i.e. the simulation exploded.
    pub fn step(&mut self) -> Result<(), RobotError> {
        self.snapshot = None;
        self.physics.step();
        self.steps += 1;
        let q = self.physics.quarantine();
        if !q.is_empty() {
            return Err(RobotError::Diverged(format!(
                "{} bodies and {} colliders became non-finite at step {}",
                q.bodies().len(),
                q.colliders().len(),
                self.steps
            )));
        }
        Ok(())
    }

    /// Makes scene queries (ray casts, the renderer) see bodies placed since the last physics
    /// step, e.g. right after a scene was built.
    ///
    /// rapier's broad phase is only updated by a step, and running its collision pipeline on
    /// the live world would consume the change tracking the next physics step relies on
    /// (rapier then trips over bodies missing from its islands). So this runs the collision
    /// pipeline on a copy of the sets and answers queries from that copy until the next step.
    pub fn refresh_queries(&mut self) {
        let p = &self.physics;
        let mut snap = QuerySnapshot {
            broad_phase: p.broad_phase.clone(),
            narrow_phase: p.narrow_phase.clone(),
            bodies: p.bodies.clone(),
            colliders: p.colliders.clone(),
        };
        CollisionPipeline::new().step(
            p.integration_parameters.prediction_distance(),
            &mut IslandManager::new(),
            &mut snap.broad_phase,
            &mut snap.narrow_phase,
            &mut snap.bodies,
            &mut snap.colliders,
            &(),
            &(),
        );
        self.snapshot = Some(Box::new(snap));
    }

    /// A query pipeline over the current state (see [`Self::refresh_queries`]).
    pub fn query_pipeline<'a>(&'a self, filter: QueryFilter<'a>) -> QueryPipeline<'a> {
        match &self.snapshot {
            Some(s) => s.broad_phase.as_query_pipeline(
                s.narrow_phase.query_dispatcher(),
                &s.bodies,
                &s.colliders,
                filter,
            ),
            None => self.physics.query_pipeline_with_filter(filter),
        }
    }

    /// Sets the colour the renderer draws `collider` with.
    pub fn paint(&mut self, collider: ColliderHandle, colour: Colour) {
        let i = collider.into_raw_parts().0 as usize;
        if self.colours.len() <= i {
            self.colours.resize(i + 1, None);
        }
        self.colours[i] = Some((collider, colour));
    }

    /// The colour of `collider` ([`Colour::GREY`] if never painted).
    pub fn colour(&self, collider: ColliderHandle) -> Colour {
        match self.colours.get(collider.into_raw_parts().0 as usize) {
            Some(&Some((h, c))) if h == collider => c,
            _ => Colour::GREY,
        }
    }

    /// Adds the table: a fixed box whose top face is the plane z = 0 under the robot base,
    /// spanning the reachable workspace, with the profile's friction and colour.
    pub fn add_table(&mut self, profile: &LabProfile) -> (RigidBodyHandle, ColliderHandle) {
        let body = self.physics.insert_body(RigidBodyBuilder::fixed());
        let collider = ColliderBuilder::cuboid(0.7, 0.8, 0.025)
            .translation(Vector::new(0.35, 0.0, -0.025))
            .friction(profile.table_friction as f32)
            .collision_groups(InteractionGroups::new(
                TABLE_GROUP,
                Group::ALL,
                InteractionTestMode::And,
            ));
        let handle = self.physics.insert_collider(collider, Some(body));
        self.paint(handle, Colour::from_f64(profile.table_colour));
        (body, handle)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ball_rests_on_the_table_under_gravity() {
        let mut world = World::new();
        world.add_table(&LabProfile::lab_a());
        let ball = world
            .physics
            .insert_body(RigidBodyBuilder::dynamic().translation(Vector::new(0.5, 0.0, 0.1)));
        world
            .physics
            .insert_collider(ColliderBuilder::ball(0.02).density(1000.0), Some(ball));
        for _ in 0..480 {
            world.step().unwrap();
        }
        let z = world.physics.bodies[ball].translation().z;
        assert!((z - 0.02).abs() < 2e-3, "{z}");
        assert_eq!(world.steps(), 480);
        assert!((world.time() - 2.0).abs() < 1e-5);
    }

    #[test]
    fn queries_see_new_bodies_before_the_first_step_and_stepping_still_works() {
        let mut world = World::new();
        world.add_table(&LabProfile::lab_a());
        let mut arm =
            crate::sim::SimArm::build(&mut world, &crate::franka::HOME, &Default::default())
                .unwrap();
        let ray = Ray::new(Vector::new(0.5, 0.0, 1.0), Vector::new(0.0, 0.0, -1.0));
        let hit = |w: &World| {
            w.query_pipeline(QueryFilter::default())
                .cast_ray(&ray, 2.0, true)
                .map(|(_, t)| t)
        };
        assert_eq!(hit(&world), None);
        world.refresh_queries();
        assert!((hit(&world).unwrap() - 1.0).abs() < 1e-4);
        for _ in 0..10 {
            arm.step(&mut world).unwrap();
        }
        assert!((hit(&world).unwrap() - 1.0).abs() < 1e-4);
    }

    #[test]
    fn colours_default_to_grey_and_can_be_painted() {
        let mut world = World::new();
        let (_, table) = world.add_table(&LabProfile::lab_c());
        assert_eq!(
            world.colour(table),
            Colour::from_f64(LabProfile::lab_c().table_colour)
        );
        world.paint(table, Colour::DARK);
        assert_eq!(world.colour(table), Colour::DARK);
        assert_eq!(World::with_rate(30).dt(), f64::from(1.0_f32 / 240.0));
    }
}
