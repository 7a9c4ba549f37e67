//! The simulated Franka Panda: a rapier multibody built from the numbers in [`crate::franka`],
//! driven by a torque-level PD controller with gravity compensation.
//!
//! Why torque control and not rapier's joint motors: acceleration-based motors sag
//! 0.3–0.4 rad under gravity (DESIGN §9), and a real Franka is torque controlled anyway. So
//! every physics step the arm computes `τ = k_g·(Kp·(q* − q) + Kd·(q̇* − q̇)) + g(q)`, clamps
//! it to the Franka torque limits and applies it as equal and opposite torques on the two
//! bodies of each joint. `q*` comes from a [`TargetInterpolator`] that ramps the 30 Hz
//! targets over the physics steps of one control period. The gravity term is computed from
//! the simulated bodies themselves (links, hand, and anything fixed to the hand by an impulse
//! joint, such as a held cup), so it compensates exactly the mass the physics sees.
//!
//! Joints are built with `contacts_enabled(false)` and every arm collider sits in
//! [`ARM_GROUP`], which does not collide with itself: overlapping capsules of adjacent links
//! would otherwise blow the multibody up. Each joint carries the Franka's reflected rotor
//! inertia ([`franka::ARMATURE`]), which is what makes the distal joints stable under an
//! explicit PD at 240 Hz.

use nalgebra::{Isometry3, Vector3};
use rapier3d::prelude::*;

use super::convert::{pose_from_rapier, pose_to_rapier, vec_from_rapier, vec_to_rapier};
use super::world::{ARM_GROUP, Colour, World};
use crate::error::{RobotError, check_finite};
use crate::franka::{self, DOF, Q_MAX, Q_MIN, TAU_MAX};
use crate::interp::TargetInterpolator;

/// PD gains and control rate of the simulated arm.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmConfig {
    /// Stiffness per joint (N·m/rad).
    pub kp: [f64; DOF],
    /// Damping per joint (N·m·s/rad).
    pub kd: [f64; DOF],
    /// A lab's gain error (1.0 nominal): stiffness is multiplied by it and damping by its
    /// square root, so the damping ratio stays nominal. (Scaling damping by the full factor
    /// put the explicit PD past its stability limit at 240 Hz for stiffer labs: at ×1.2 joints
    /// 1 and 3 fell into a 120 Hz limit cycle, torques saturated at ±87 N·m in opposite
    /// directions, and the TCP wandered by ~8 mm, a numerical artefact rather than a lab
    /// property.)
    pub gain_scale: f64,
    /// Policy control rate (Hz): targets arrive this often.
    pub control_hz: u32,
    /// Half the opening between the fingers (m), Franka Hand: at most 0.04.
    pub finger_half_opening: f64,
}

impl Default for ArmConfig {
    fn default() -> Self {
        ArmConfig {
            kp: [600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0],
            kd: [50.0, 50.0, 50.0, 40.0, 12.0, 8.0, 5.0],
            gain_scale: 1.0,
            control_hz: 30,
            finger_half_opening: 0.04,
        }
    }
}

/// The simulated Franka Panda inside a [`World`].
pub struct SimArm {
    base: RigidBodyHandle,
    links: [RigidBodyHandle; DOF],
    joints: [MultibodyJointHandle; DOF],
    hand: RigidBodyHandle,
    fingers: [ColliderHandle; 2],
    colliders: Vec<ColliderHandle>,
    kp: [f64; DOF],
    kd: [f64; DOF],
    interp: TargetInterpolator,
    last_torques: [f64; DOF],
}

/// Capsules approximating each link's shape, as segment end points in the link's DH frame and
/// a radius. Link 0 is the base.
type Capsule = ([f64; 3], [f64; 3], f64);
const BASE_CAPSULE: Capsule = ([0.0, 0.0, 0.06], [0.0, 0.0, 0.14], 0.07);
const LINK_CAPSULES: [&[Capsule]; DOF] = [
    &[([0.0, 0.0, -0.19], [0.0, 0.0, -0.02], 0.06)],
    &[([0.0, 0.0, -0.05], [0.0, -0.18, 0.0], 0.06)],
    &[
        ([0.0, 0.0, -0.13], [0.0, 0.0, -0.01], 0.06),
        ([0.0, 0.0, 0.0], [0.0825, 0.0, 0.0], 0.055),
    ],
    &[([0.0, 0.0, -0.02], [-0.0825, 0.1, 0.0], 0.055)],
    &[([0.0, 0.04, -0.27], [0.0, 0.0, -0.03], 0.05)],
    &[([0.0, 0.0, -0.01], [0.088, 0.0, 0.0], 0.05)],
    &[([0.0, 0.0, 0.0], [0.0, 0.0, 0.08], 0.045)],
];

fn arm_groups() -> InteractionGroups {
    InteractionGroups::new(ARM_GROUP, !ARM_GROUP, InteractionTestMode::And)
}

fn capsule(a: [f64; 3], b: [f64; 3], r: f64) -> ColliderBuilder {
    let v = |p: [f64; 3]| Vector::new(p[0] as f32, p[1] as f32, p[2] as f32);
    ColliderBuilder::capsule_from_endpoints(v(a), v(b), r as f32)
        .density(0.0)
        .friction(0.8)
        .collision_groups(arm_groups())
}

fn mass_properties(inertial: &franka::Inertial) -> MassProperties {
    let t = inertial.tensor();
    let m = rapier3d::math::Matrix::from_cols_array(&[
        t[(0, 0)] as f32,
        t[(1, 0)] as f32,
        t[(2, 0)] as f32,
        t[(0, 1)] as f32,
        t[(1, 1)] as f32,
        t[(2, 1)] as f32,
        t[(0, 2)] as f32,
        t[(1, 2)] as f32,
        t[(2, 2)] as f32,
    ]);
    let c = inertial.com;
    MassProperties::with_inertia_matrix(
        Vector::new(c[0] as f32, c[1] as f32, c[2] as f32),
        inertial.mass as f32,
        m,
    )
}

/// Rotation taking rapier's revolute axis (local x) onto the DH joint axis (local z).
fn x_to_z() -> nalgebra::UnitQuaternion<f64> {
    nalgebra::UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2)
}

impl SimArm {
    /// Builds the arm with its base at the world origin, in configuration `q0`.
    pub fn build(
        world: &mut World,
        q0: &[f64; DOF],
        config: &ArmConfig,
    ) -> Result<SimArm, RobotError> {
        franka::check_limits(q0)?;
        check_finite("PD gains", &config.kp)?;
        check_finite("PD gains", &config.kd)?;
        if !(config.gain_scale.is_finite() && config.gain_scale > 0.0) || config.control_hz == 0 {
            return Err(RobotError::InvalidProfile(format!(
                "gain scale {} / control rate {} Hz",
                config.gain_scale, config.control_hz
            )));
        }
        let physics = &mut world.physics;
        let frames = franka::link_frames(q0);
        let mut colliders = Vec::new();

        let base = physics.insert_body(RigidBodyBuilder::fixed());
        let (a, b, r) = BASE_CAPSULE;
        colliders.push(physics.insert_collider(capsule(a, b, r), Some(base)));

        let mut links = [base; DOF];
        let mut joints = Vec::with_capacity(DOF);
        let mut parent = base;
        for i in 0..DOF {
            let body = RigidBodyBuilder::dynamic()
                .pose(pose_to_rapier(&frames[i]))
                .additional_mass_properties(mass_properties(&franka::LINKS[i]))
                .can_sleep(false);
            let body = physics.insert_body(body);
            for &(a, b, r) in LINK_CAPSULES[i] {
                colliders.push(physics.insert_collider(capsule(a, b, r), Some(body)));
            }
            // Parent-side frame: the DH offset of joint i (its angle-independent part), with
            // rapier's revolute x axis turned onto the DH z axis; child-side: the same turn.
            let row = &franka::DH[i];
            let offset = franka::dh_transform(row, 0.0);
            let frame1 = Isometry3::from_parts(offset.translation, offset.rotation * x_to_z());
            let frame2 = Isometry3::from_parts(nalgebra::Translation3::identity(), x_to_z());
            let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                .local_frame1(pose_to_rapier(&frame1))
                .local_frame2(pose_to_rapier(&frame2))
                .limits(JointAxis::AngX, [Q_MIN[i] as f32, Q_MAX[i] as f32])
                .contacts_enabled(false)
                .build();
            let handle = physics
                .multibody_joints
                .insert(parent, body, joint, true)
                .ok_or_else(|| RobotError::Diverged("rapier refused an arm joint".into()))?;
            joints.push(handle);
            links[i] = body;
            parent = body;
        }

        // The hand: fixed to the flange, rotated −45° about its axis, with two fingers.
        let flange_to_hand = franka::flange_offset() * franka::hand_offset();
        let hand_pose = frames[DOF - 1] * flange_to_hand;
        let hand = physics.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(pose_to_rapier(&hand_pose))
                .additional_mass_properties(mass_properties(&franka::HAND))
                .can_sleep(false),
        );
        let palm = ColliderBuilder::cuboid(0.03, 0.1, 0.03)
            .translation(Vector::new(0.0, 0.0, 0.03))
            .density(0.0)
            .collision_groups(arm_groups());
        colliders.push(physics.insert_collider(palm, Some(hand)));
        let mut fingers = Vec::with_capacity(2);
        for side in [-1.0f32, 1.0] {
            let y = side * (config.finger_half_opening.clamp(0.0, 0.04) as f32 + 0.009);
            let finger = ColliderBuilder::cuboid(0.01, 0.009, 0.025)
                .translation(Vector::new(0.0, y, franka::TCP_D as f32 - 0.02))
                .density(0.0)
                .friction(1.0)
                .collision_groups(arm_groups());
            let h = physics.insert_collider(finger, Some(hand));
            colliders.push(h);
            fingers.push(h);
        }
        let hand_joint = GenericJointBuilder::new(JointAxesMask::LOCKED_FIXED_AXES)
            .local_frame1(pose_to_rapier(&flange_to_hand))
            .contacts_enabled(false)
            .build();
        physics
            .multibody_joints
            .insert(links[DOF - 1], hand, hand_joint, true)
            .ok_or_else(|| RobotError::Diverged("rapier refused the hand joint".into()))?;

        let joints: [MultibodyJointHandle; DOF] = joints
            .try_into()
            .map_err(|_| RobotError::Diverged("arm joint count".into()))?;
        let period = 1.0 / f64::from(config.control_hz);
        let ticks = ((1.0 / world.dt()) * period).round().max(1.0) as u32;
        let g = config.gain_scale;
        let mut arm = SimArm {
            base,
            links,
            joints,
            hand,
            fingers: [fingers[0], fingers[1]],
            colliders,
            kp: config.kp.map(|k| k * g),
            kd: config.kd.map(|k| k * g.sqrt()),
            interp: TargetInterpolator::new(*q0, ticks, period),
            last_torques: [0.0; DOF],
        };
        for &c in &arm.colliders {
            world.paint(c, Colour::ARM);
        }
        for &c in &arm.fingers {
            world.paint(c, Colour::DARK);
        }
        for &b in arm.links.iter().chain(std::iter::once(&arm.hand)) {
            let physics = &mut world.physics;
            if let Some(rb) = physics.bodies.get_mut(b) {
                rb.recompute_mass_properties_from_colliders(&physics.colliders);
            }
        }
        arm.teleport(world, q0)?;
        if let Some((mb, _)) = world.physics.multibody_joints.get_mut(arm.joints[0]) {
            let n = mb.ndofs();
            let armature = mb.armature_mut();
            for i in 0..n.min(DOF) {
                armature[i] = franka::ARMATURE[i] as f32;
            }
        }
        Ok(arm)
    }

    /// The fixed base body.
    pub fn base(&self) -> RigidBodyHandle {
        self.base
    }

    /// The body of link `i` (0-based: link 1 is `link(0)`).
    pub fn link(&self, i: usize) -> Option<RigidBodyHandle> {
        self.links.get(i).copied()
    }

    /// The hand body, fixed at the flange: attach held objects to it with a fixed impulse
    /// joint (its frame is the Franka Hand frame, z along the approach direction, TCP at
    /// `z = franka::TCP_D`).
    pub fn hand(&self) -> RigidBodyHandle {
        self.hand
    }

    /// The two finger colliders (on the hand body).
    pub fn fingers(&self) -> [ColliderHandle; 2] {
        self.fingers
    }

    /// Every collider of the arm (base, links, palm, fingers).
    pub fn colliders(&self) -> &[ColliderHandle] {
        &self.colliders
    }

    /// Whether `body` is part of the arm.
    pub fn owns_body(&self, body: RigidBodyHandle) -> bool {
        body == self.base || body == self.hand || self.links.contains(&body)
    }

    /// The simulated pose of the TCP (from the hand body, not from the model).
    pub fn tcp_pose(&self, world: &World) -> Isometry3<f64> {
        pose_from_rapier(world.physics.bodies[self.hand].position())
            * Isometry3::translation(0.0, 0.0, franka::TCP_D)
    }

    /// The simulated pose of the hand frame.
    pub fn hand_pose(&self, world: &World) -> Isometry3<f64> {
        pose_from_rapier(world.physics.bodies[self.hand].position())
    }

    /// Sets the joint targets of the next control period. Targets outside the joint limits are
    /// clamped into them (a real Franka would reject them); non-finite ones are an error.
    pub fn set_joint_targets(&mut self, q: [f64; DOF]) -> Result<(), RobotError> {
        check_finite("joint targets", &q)?;
        self.interp.set_target(franka::clamp_to_limits(&q));
        Ok(())
    }

    /// The target of the current control period.
    pub fn joint_targets(&self) -> [f64; DOF] {
        self.interp.target()
    }

    /// Measured joint positions (rad).
    pub fn joint_positions(&self, world: &World) -> [f64; DOF] {
        let mut q = [0.0; DOF];
        for (i, h) in self.joints.iter().enumerate() {
            if let Some((mb, link)) = world.physics.multibody_joints.get(*h)
                && let Some(l) = mb.link(link)
            {
                q[i] = f64::from(l.joint.coords()[3]);
            }
        }
        q
    }

    /// Measured joint velocities (rad/s).
    pub fn joint_velocities(&self, world: &World) -> [f64; DOF] {
        let mut v = [0.0; DOF];
        for (i, h) in self.joints.iter().enumerate() {
            if let Some((mb, link)) = world.physics.multibody_joints.get(*h)
                && let Some(l) = mb.link(link)
            {
                let jv = mb.joint_velocity(l);
                if !jv.is_empty() {
                    v[i] = f64::from(jv[0]);
                }
            }
        }
        v
    }

    /// Torques applied in the last physics step (N·m, after clamping).
    pub fn last_torques(&self) -> [f64; DOF] {
        self.last_torques
    }

    /// Puts the arm at `q` at rest, and the controller's setpoint with it.
    pub fn teleport(&mut self, world: &mut World, q: &[f64; DOF]) -> Result<(), RobotError> {
        franka::check_limits(q)?;
        let current = self.joint_positions(world);
        let physics = &mut world.physics;
        for (i, h) in self.joints.iter().enumerate() {
            if let Some((mb, link)) = physics.multibody_joints.get_mut(*h)
                && let Some(l) = mb.link_mut(link)
            {
                l.joint.apply_displacement(&[(q[i] - current[i]) as f32]);
            }
        }
        if let Some((mb, _)) = physics.multibody_joints.get_mut(self.joints[0]) {
            mb.generalized_velocity_mut().fill(0.0);
            mb.forward_kinematics(&physics.bodies, true);
            mb.update_rigid_bodies(&mut physics.bodies, true);
        }
        for &b in self.links.iter().chain(std::iter::once(&self.hand)) {
            if let Some(rb) = physics.bodies.get_mut(b) {
                rb.set_linvel(Vector::ZERO, true);
                rb.set_angvel(Vector::ZERO, true);
            }
        }
        self.interp.reset(*q);
        Ok(())
    }

    /// Gravity-compensation torques from the simulated bodies: links, hand, and every body
    /// fixed to the hand by an impulse joint.
    pub fn gravity_compensation(&self, world: &World) -> [f64; DOF] {
        let physics = &world.physics;
        let g = vec_from_rapier(physics.gravity);
        // (first joint that carries it, mass, world COM)
        let mut loads: Vec<(usize, f64, Vector3<f64>)> = Vec::with_capacity(DOF + 4);
        for (i, &b) in self.links.iter().enumerate() {
            let rb = &physics.bodies[b];
            loads.push((
                i,
                f64::from(rb.mass()),
                vec_from_rapier(rb.center_of_mass()),
            ));
        }
        let hand = &physics.bodies[self.hand];
        loads.push((
            DOF - 1,
            f64::from(hand.mass()),
            vec_from_rapier(hand.center_of_mass()),
        ));
        for (a, b, _, _) in physics.impulse_joints.attached_joints(self.hand) {
            let other = if a == self.hand { b } else { a };
            if let Some(rb) = physics.bodies.get(other)
                && rb.is_dynamic()
                && !self.owns_body(other)
            {
                loads.push((
                    DOF - 1,
                    f64::from(rb.mass()),
                    vec_from_rapier(rb.center_of_mass()),
                ));
            }
        }
        let mut tau = [0.0; DOF];
        for (j, &link) in self.links.iter().enumerate() {
            let pose = physics.bodies[link].position();
            let axis = vec_from_rapier(pose.rotation * Vector::Z);
            let origin = vec_from_rapier(pose.translation);
            for &(last, m, c) in &loads {
                if last >= j {
                    tau[j] -= axis.dot(&(c - origin).cross(&(g * m)));
                }
            }
        }
        tau
    }

    /// Computes and applies this physics step's joint torques. Call once before every
    /// [`World::step`].
    pub fn apply_control(&mut self, world: &mut World) {
        let (setpoint, setpoint_vel) = self.interp.tick();
        let q = self.joint_positions(world);
        let dq = self.joint_velocities(world);
        let g = self.gravity_compensation(world);
        let mut tau = [0.0; DOF];
        for i in 0..DOF {
            let t =
                self.kp[i] * (setpoint[i] - q[i]) + self.kd[i] * (setpoint_vel[i] - dq[i]) + g[i];
            tau[i] = if t.is_finite() {
                t.clamp(-TAU_MAX[i], TAU_MAX[i])
            } else {
                0.0
            };
        }
        let physics = &mut world.physics;
        for &b in self.links.iter() {
            if let Some(rb) = physics.bodies.get_mut(b) {
                rb.reset_torques(false);
            }
        }
        for (i, &t) in tau.iter().enumerate() {
            let axis =
                vec_from_rapier(physics.bodies[self.links[i]].position().rotation * Vector::Z);
            let torque = vec_to_rapier(&(axis * t));
            physics.bodies[self.links[i]].add_torque(torque, true);
            if i > 0 {
                physics.bodies[self.links[i - 1]].add_torque(-torque, true);
            }
        }
        self.last_torques = tau;
    }

    /// One physics step: control, then physics.
    pub fn step(&mut self, world: &mut World) -> Result<(), RobotError> {
        self.apply_control(world);
        world.step()
    }

    /// The physics steps in one control period.
    pub fn steps_per_action(&self) -> u32 {
        self.interp.ticks_per_period()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn max_err(a: &[f64; DOF], b: &[f64; DOF]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    }

    fn arm_at(q: &[f64; DOF]) -> (World, SimArm) {
        let mut world = World::new();
        let arm = SimArm::build(&mut world, q, &ArmConfig::default()).unwrap();
        (world, arm)
    }

    #[test]
    fn the_built_arm_matches_forward_kinematics() {
        let (world, arm) = arm_at(&franka::HOME);
        let q = arm.joint_positions(&world);
        assert!(max_err(&q, &franka::HOME) < 1e-5, "{q:?}");
        let tcp = arm.tcp_pose(&world);
        let model = franka::fk_tcp(&franka::HOME);
        assert!((tcp.translation.vector - model.translation.vector).norm() < 1e-4);
        assert!(tcp.rotation.angle_to(&model.rotation) < 1e-4);
    }

    #[test]
    fn gravity_compensation_matches_the_model() {
        let (world, arm) = arm_at(&franka::HOME_LOW);
        let sim = arm.gravity_compensation(&world);
        let model = franka::gravity_torques(&franka::HOME_LOW, Vector3::new(0.0, 0.0, -9.81));
        assert!(max_err(&sim, &model) < 1e-3, "{sim:?} vs {model:?}");
    }

    #[test]
    fn holds_home_under_gravity_with_steady_state_error_below_0_01_rad() {
        let (mut world, mut arm) = arm_at(&franka::HOME);
        arm.set_joint_targets(franka::HOME).unwrap();
        for _ in 0..480 {
            arm.step(&mut world).unwrap();
        }
        let q = arm.joint_positions(&world);
        let e = max_err(&q, &franka::HOME);
        assert!(e < 0.01, "steady-state error {e}");
        assert!(arm.joint_velocities(&world).iter().all(|v| v.abs() < 0.01));
    }

    #[test]
    fn step_response_settles_within_2_mrad_in_one_second() {
        let (mut world, mut arm) = arm_at(&franka::HOME);
        let mut target = franka::HOME;
        for (i, t) in target.iter_mut().enumerate() {
            *t += if i % 2 == 0 { 0.2 } else { -0.2 };
        }
        arm.set_joint_targets(target).unwrap();
        let mut peak_tau = [0.0f64; DOF];
        for _ in 0..240 {
            arm.step(&mut world).unwrap();
            for (p, t) in peak_tau.iter_mut().zip(arm.last_torques()) {
                *p = p.max(t.abs());
            }
        }
        let e = max_err(&arm.joint_positions(&world), &target);
        assert!(e < 2e-3, "error after 1 s: {e}");
        for i in 0..DOF {
            assert!(peak_tau[i] <= TAU_MAX[i] + 1e-9);
        }
    }

    #[test]
    fn tracks_a_30_hz_trajectory_with_small_lag() {
        let (mut world, mut arm) = arm_at(&franka::HOME);
        let mut worst: f64 = 0.0;
        for k in 0..90 {
            let t = f64::from(k) / 30.0;
            let mut target = franka::HOME;
            target[0] += 0.3 * (t * 2.0).sin();
            target[3] += 0.2 * (t * 2.0).sin();
            arm.set_joint_targets(target).unwrap();
            for _ in 0..arm.steps_per_action() {
                arm.step(&mut world).unwrap();
            }
            if k > 15 {
                worst = worst.max(max_err(&arm.joint_positions(&world), &target));
            }
        }
        assert!(worst < 0.05, "tracking error {worst}");
    }

    #[test]
    fn compensates_a_held_payload_fixed_to_the_hand() {
        let (mut world, mut arm) = arm_at(&franka::HOME_LOW);
        // A 0.6 kg cup held 10 cm beyond the TCP.
        let hand = arm.hand_pose(&world);
        let held = hand * Isometry3::translation(0.0, 0.0, franka::TCP_D + 0.1);
        let body = world.physics.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(pose_to_rapier(&held))
                .additional_mass_properties(MassProperties::new(
                    Vector::ZERO,
                    0.6,
                    Vector::splat(1e-3),
                )),
        );
        let joint = FixedJointBuilder::new()
            .local_frame1(pose_to_rapier(&hand.inv_mul(&held)))
            .contacts_enabled(false);
        world
            .physics
            .impulse_joints
            .insert(arm.hand(), body, joint, true);
        for _ in 0..480 {
            arm.step(&mut world).unwrap();
        }
        let e = max_err(&arm.joint_positions(&world), &franka::HOME_LOW);
        assert!(e < 0.01, "steady-state error with payload {e}");
        // The compensation includes the payload: 0.6 kg at ~0.5 m loads the shoulder.
        let with = arm.gravity_compensation(&world)[1];
        let model =
            franka::gravity_torques(&arm.joint_positions(&world), Vector3::new(0.0, 0.0, -9.81))[1];
        assert!((with - model).abs() > 1.5, "{with} vs {model}");
    }

    #[test]
    fn softer_gains_track_worse() {
        let lag = |gain_scale: f64| {
            let mut world = World::new();
            let config = ArmConfig {
                gain_scale,
                ..ArmConfig::default()
            };
            let mut arm = SimArm::build(&mut world, &franka::HOME, &config).unwrap();
            let mut target = franka::HOME;
            // Small enough that no torque saturates: the gains alone set the response.
            target[1] += 0.05;
            arm.set_joint_targets(target).unwrap();
            // Integrated absolute error over half a second: softer gains are slower.
            let mut sum = 0.0;
            for _ in 0..120 {
                arm.step(&mut world).unwrap();
                sum += (arm.joint_positions(&world)[1] - target[1]).abs() * world.dt();
            }
            sum
        };
        let (soft, stiff) = (lag(0.6), lag(1.4));
        assert!(soft > stiff * 1.2, "soft {soft} stiff {stiff}");
    }

    #[test]
    fn bad_targets_are_rejected_or_clamped() {
        let (_, mut arm) = arm_at(&franka::HOME);
        let mut nan = franka::HOME;
        nan[2] = f64::NAN;
        assert!(arm.set_joint_targets(nan).is_err());
        arm.set_joint_targets([9.0; DOF]).unwrap();
        franka::check_limits(&arm.joint_targets()).unwrap();
        let mut world = World::new();
        assert!(SimArm::build(&mut world, &[0.0; DOF], &ArmConfig::default()).is_err());
    }
}
