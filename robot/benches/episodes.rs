//! Full 299-step expert episodes per task through the environment recipe, rendering every
//! observation at the RB2 resolution (160×120): the cost of one demonstration or one test
//! trial on one core. Goal (issue 6): ≤ 3 s of CPU per episode.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests and benches may panic on a broken fixture

use rb2_protocol::task::{Split, Task};
use rb2_robot::campaign::expert_episode;
use rb2_robot::env::{EnvConfig, SimEnv};
use rb2_robot::profile::LabProfile;
use rb2_robot::tasks::granular::SCOOPING;

fn main() {
    divan::main();
}

#[divan::bench(args = Task::ALL, sample_count = 3, sample_size = 1)]
fn expert_episode_160x120(bencher: divan::Bencher, task: Task) {
    let instance = task.protocol().instances(Split::Train, 0)[0].clone();
    let mut env = SimEnv::sim(LabProfile::lab_a(), EnvConfig::default()).unwrap();
    bencher.bench_local(|| expert_episode(&mut env, &instance, 1).unwrap().meta.metric);
}

/// Scooping per bowl material (the first instance of each: lentils, rice and beans are the
/// training materials, pasta the test one): grain size, count and shape differ, so the
/// per-task figure above (lentils) is not the worst case.
#[divan::bench(args = ["lentils", "rice", "beans", "pasta"], sample_count = 3, sample_size = 1)]
fn scooping_by_material(bencher: divan::Bencher, material: &str) {
    let index = SCOOPING
        .iter()
        .position(|m| m.name == material)
        .expect("a scooping material") as u16;
    let protocol = Task::Scooping.protocol();
    let Some(instance) = [Split::Train, Split::Test]
        .into_iter()
        .flat_map(|split| protocol.instances(split, 0))
        .find(|i| i.object.material == index)
    else {
        return;
    };
    let mut env = SimEnv::sim(LabProfile::lab_a(), EnvConfig::default()).unwrap();
    bencher.bench_local(|| expert_episode(&mut env, &instance, 1).unwrap().meta.metric);
}
