//! Full 299-step expert episodes per task through the environment recipe, rendering every
//! observation at the RB2 resolution (160×120): the cost of one demonstration or one test
//! trial on one core. Goal (issue 6): ≤ 3 s of CPU per episode.

use rb2_protocol::task::{Split, Task};
use rb2_robot::campaign::expert_episode;
use rb2_robot::env::{EnvConfig, SimEnv};
use rb2_robot::profile::LabProfile;

fn main() {
    divan::main();
}

#[divan::bench(args = Task::ALL, sample_count = 3, sample_size = 1)]
fn expert_episode_160x120(bencher: divan::Bencher, task: Task) {
    let instance = task.protocol().instances(Split::Train, 0)[0].clone();
    let mut env = SimEnv::sim(LabProfile::lab_a(), EnvConfig::default()).unwrap();
    bencher.bench_local(|| expert_episode(&mut env, &instance, 1).unwrap().meta.metric);
}
