//! Robot-core timings: physics step of the arm alone, one 120×160 frame, kinematics.
//!
//! Run with `cargo bench -p rb2-robot --bench core`; figures go to BENCHMARKS.md ("Robot").

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests and benches may panic on a broken fixture

use divan::{Bencher, black_box};
use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;
use rb2_protocol::task::{Split, Task};
use rb2_robot::franka::{self, IkOptions};
use rb2_robot::profile::LabProfile;
use rb2_robot::render::{DEFAULT_HEIGHT, DEFAULT_WIDTH, Renderer, StaticLayer};
use rb2_robot::sim::{ArmConfig, SimArm, World};

fn main() {
    divan::main();
}

/// One 1/240 s physics step of the arm alone, PD + gravity compensation included.
#[divan::bench]
fn arm_physics_step(bencher: Bencher) {
    let mut world = World::new();
    let mut arm = SimArm::build(&mut world, &franka::HOME, &ArmConfig::default()).unwrap();
    let mut k = 0u32;
    bencher.bench_local(|| {
        k += 1;
        if k.is_multiple_of(8) {
            let mut q = franka::HOME;
            q[0] = 0.3 * (f64::from(k) * 1e-3).sin();
            arm.set_joint_targets(q).unwrap();
        }
        arm.step(&mut world).unwrap();
    });
}

fn arm_on_table(profile: &LabProfile) -> World {
    let mut world = World::new();
    world.add_table(profile);
    SimArm::build(&mut world, &franka::HOME, &ArmConfig::default()).unwrap();
    world.refresh_queries();
    world
}

/// One 120×160 frame of the arm over an empty table.
#[divan::bench]
fn render_120x160_arm_and_table(bencher: Bencher) {
    let profile = LabProfile::lab_a();
    let world = arm_on_table(&profile);
    let renderer = Renderer::new(&profile, DEFAULT_WIDTH, DEFAULT_HEIGHT).unwrap();
    bencher.bench_local(|| black_box(renderer.render(&world)));
}

/// Each task's first training scene under lab-a, as an episode starts (grains not settled).
fn task_scene(task: &str) -> (World, Renderer) {
    let task: Task = task.parse().unwrap();
    let profile = LabProfile::lab_a();
    let instance = task.protocol().instances(Split::Train, 0)[0].clone();
    let mut world = World::new();
    let q0 = rb2_robot::tasks::start_configuration(task);
    let arm = SimArm::build(&mut world, &q0, &ArmConfig::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let _scene =
        rb2_robot::tasks::build_scene(&mut world, &arm, &instance, &profile, &mut rng).unwrap();
    world.refresh_queries();
    let renderer = Renderer::new(&profile, DEFAULT_WIDTH, DEFAULT_HEIGHT).unwrap();
    (world, renderer)
}

/// One 120×160 frame of each task's first training scene, every ray cast (pouring and
/// scooping hold hundreds of grains).
#[divan::bench(args = ["pouring", "scooping", "zipping", "insertion"])]
fn render_120x160_task_scene(bencher: Bencher, task: &str) {
    let (world, renderer) = task_scene(task);
    bencher.bench_local(|| black_box(renderer.render(&world)));
}

/// One 120×160 episode frame: what an episode pays per observation, i.e. the layered render
/// (fixed bodies cast once per episode, kept in the static layer) plus sensor noise.
#[divan::bench(args = ["pouring", "scooping", "zipping", "insertion"])]
fn episode_frame_120x160(bencher: Bencher, task: &str) {
    let (world, renderer) = task_scene(task);
    let mut layer = StaticLayer::default();
    let mut noise = ChaCha8Rng::seed_from_u64(1);
    renderer.render_layered_noisy(&world, &mut layer, &mut noise);
    bencher
        .bench_local(|| black_box(renderer.render_layered_noisy(&world, &mut layer, &mut noise)));
}

/// Forward kinematics to the TCP.
#[divan::bench]
fn fk_tcp() -> nalgebra::Isometry3<f64> {
    franka::fk_tcp(black_box(&franka::HOME))
}

/// Damped-least-squares IK from home to a table-top pose 25 cm away.
#[divan::bench]
fn ik_from_home() -> [f64; 7] {
    let target = franka::fk_tcp(&[0.2, 0.1, 0.0, -1.9, 0.0, 2.0, 0.985]);
    franka::ik(black_box(&target), &franka::HOME, &IkOptions::default()).unwrap()
}
