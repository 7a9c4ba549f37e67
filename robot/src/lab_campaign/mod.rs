//! A lab's campaign (`rb2 campaign`): every method on the protocol's test instances, on the
//! lab's backend, in a seeded interleaved order, journaled trial by trial.
//!
//! [`plan::CampaignPlan`] is the campaign file (methods with their identities, the schedule);
//! [`journal::Journal`] records each finished trial durably; [`run`] executes the schedule's
//! unfinished slots, so running again after a crash resumes where it stopped without
//! re-running or double-counting a trial; [`results`] turns each finished method into the
//! results file `rb2 submit` signs (trials in instance order, so the same campaign always
//! gives the same EvalRun, which the board counts once however often it is submitted).
//! [`attended::run_attended`] is the same loop on a real robot, with an operator placing
//! each object and reading off each metric.

pub mod attended;
pub mod journal;
pub mod plan;

use rb2_protocol::results::{EvalResults, MethodInfo, TrialResult, is_success};
use std::collections::BTreeMap;

use rb2_protocol::task::Split;

use crate::campaign::{CampaignError, episode_seed, run_trial};
use crate::env::{EnvConfig, SimEnv};
use crate::policy::Policy;
use crate::profile::LabProfile;
use journal::{Journal, JournalEntry};
use plan::CampaignPlan;

/// Progress of a campaign: trials done of the total, per method and in all.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Status {
    pub done: usize,
    pub total: usize,
    /// (method, done, total) in plan order.
    pub methods: Vec<(String, usize, usize)>,
}

pub fn status(plan: &CampaignPlan, done: &BTreeMap<usize, JournalEntry>) -> Status {
    let methods = plan
        .methods
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let n = done
                .keys()
                .filter(|k| plan.schedule.get(**k).is_some_and(|s| s.method == i))
                .count();
            (m.name.clone(), n, plan.instances)
        })
        .collect();
    Status {
        done: done.len(),
        total: plan.schedule.len(),
        methods,
    }
}

/// Runs every unfinished slot of `plan` with `policies` (one per planned method, in plan
/// order) under `profile`, journaling each trial before the next starts. `progress` gets
/// (done, total, entry) after each trial.
pub fn run(
    plan: &CampaignPlan,
    journal: &mut Journal,
    policies: &mut [Box<dyn Policy>],
    profile: &LabProfile,
    progress: &mut dyn FnMut(usize, usize, &JournalEntry),
) -> Result<Status, CampaignError> {
    check_policies(plan, policies)?;
    let instances = plan.test_instances();
    let (width, height) = plan.image;
    let mut env = SimEnv::sim(
        profile.clone(),
        EnvConfig {
            width,
            height,
            horizon: None,
        },
    )?;
    let total = plan.schedule.len();
    for (k, slot) in plan.schedule.iter().enumerate() {
        if journal.done().contains_key(&k) {
            continue;
        }
        let (instance, policy, method) = slot_parts(plan, &instances, policies, k, slot)?;
        // Every method meets instance i with the same simulator seed.
        let seed = episode_seed(plan.seed, slot.instance);
        let metric = run_trial(&mut env, &mut **policy, instance, seed)?;
        let entry = entry(plan, k, &method.name, instance, metric);
        journal.append(entry.clone())?;
        progress(journal.done().len(), total, &entry);
    }
    Ok(status(plan, journal.done()))
}

/// Slot `k`'s instance, policy and planned method.
fn slot_parts<'a, 'p>(
    plan: &'a CampaignPlan,
    instances: &'a [rb2_protocol::task::TaskInstance],
    policies: &'p mut [Box<dyn Policy>],
    k: usize,
    slot: &plan::Slot,
) -> Result<
    (
        &'a rb2_protocol::task::TaskInstance,
        &'p mut Box<dyn Policy>,
        &'a plan::PlannedMethod,
    ),
    CampaignError,
> {
    match (
        instances.get(slot.instance),
        policies.get_mut(slot.method),
        plan.methods.get(slot.method),
    ) {
        (Some(i), Some(p), Some(m)) => Ok((i, p, m)),
        _ => Err(CampaignError::Settings(format!("slot {k} is out of range"))),
    }
}

/// The journal entry of slot `k`, finished with `metric`.
fn entry(
    plan: &CampaignPlan,
    k: usize,
    method: &str,
    instance: &rb2_protocol::task::TaskInstance,
    metric: f64,
) -> JournalEntry {
    JournalEntry {
        slot: k,
        method: method.to_string(),
        object: instance.object.id,
        position: instance.position.id,
        metric,
        success: is_success(plan.task, metric),
    }
}

/// One policy per planned method, each still what was planned (same identity hashes).
fn check_policies(plan: &CampaignPlan, policies: &[Box<dyn Policy>]) -> Result<(), CampaignError> {
    if policies.len() != plan.methods.len() {
        return Err(CampaignError::Settings(format!(
            "{} policies for {} planned methods",
            policies.len(),
            plan.methods.len()
        )));
    }
    for (p, m) in policies.iter().zip(&plan.methods) {
        if p.identity() != m.identity {
            return Err(CampaignError::IdentityChanged {
                method: m.name.clone(),
            });
        }
    }
    Ok(())
}

/// The results file of every method whose trials have all finished, in plan order.
pub fn results(plan: &CampaignPlan, done: &BTreeMap<usize, JournalEntry>) -> Vec<EvalResults> {
    let mut out = Vec::new();
    for (i, m) in plan.methods.iter().enumerate() {
        let mut trials: Vec<(usize, TrialResult)> = plan
            .schedule
            .iter()
            .enumerate()
            .filter(|(_, s)| s.method == i)
            .filter_map(|(k, s)| {
                done.get(&k).map(|e| {
                    (
                        s.instance,
                        TrialResult {
                            object: e.object,
                            position: e.position,
                            split: Split::Test,
                            metric: e.metric,
                            success: e.success,
                        },
                    )
                })
            })
            .collect();
        if trials.len() != plan.instances {
            continue;
        }
        trials.sort_by_key(|(instance, _)| *instance);
        out.push(EvalResults {
            task: plan.task,
            protocol_version: plan.protocol_version,
            method: MethodInfo::new(&m.name, &m.version, m.identity),
            campaign: plan.campaign.clone(),
            profile: plan.profile.clone(),
            seed: plan.seed,
            trials: trials.into_iter().map(|(_, t)| t).collect(),
        });
    }
    out
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;
    use crate::policy::ExpertPolicy;
    use plan::PlannedMethod;
    use rb2_protocol::task::Task;

    fn plan(instances: usize) -> CampaignPlan {
        expert_plan(Task::Zipping, &["expert-a", "expert-b"], 3, instances)
    }

    /// A plan of scripted experts named `names` on `task`'s first `instances` instances.
    pub(crate) fn expert_plan(
        task: Task,
        names: &[&str],
        seed: u64,
        instances: usize,
    ) -> CampaignPlan {
        let m = |name: &&str| PlannedMethod {
            name: (*name).into(),
            version: "1".into(),
            policy: "expert".into(),
            identity: ExpertPolicy::new().identity(),
        };
        CampaignPlan::new(
            &task.protocol(),
            "c1",
            "lab-a",
            seed,
            (8, 6),
            names.iter().map(m).collect(),
            Some(instances),
        )
        .unwrap()
    }

    fn policies() -> Vec<Box<dyn Policy>> {
        vec![Box::new(ExpertPolicy::new()), Box::new(ExpertPolicy::new())]
    }

    #[test]
    fn a_journal_has_one_writer_at_a_time_and_readers_beside_it() {
        let dir = tempfile_dir("one-writer");
        let path = dir.join("c.json.journal");
        let plan = plan(2);
        let first = Journal::open(&path, &plan).unwrap();
        let second = Journal::open(&path, &plan);
        assert!(
            matches!(second, Err(journal::JournalError::Busy { .. })),
            "a second writer was let in"
        );
        // Status and results read beside the writer.
        assert!(Journal::read(&path, &plan).unwrap().is_empty());
        drop(first);
        assert!(
            Journal::open(&path, &plan).is_ok(),
            "the lock outlived its run"
        );
    }

    #[test]
    fn a_run_cut_short_resumes_without_repeating_a_trial() {
        let dir = tempfile_dir("resume");
        let path = dir.join("c.journal");
        let plan = plan(2);
        let profile = LabProfile::lab_a();
        // Stop after two trials (as a crash would), by failing the progress callback's host.
        let mut journal = Journal::open(&path, &plan).unwrap();
        let cut = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            run(
                &plan,
                &mut journal,
                &mut policies(),
                &profile,
                &mut |d, _, _| {
                    assert!(d < 2, "stop here");
                },
            )
        }));
        assert!(cut.is_err());
        drop(journal);
        // A torn half-line as a kill -9 mid-write would leave.
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .unwrap();
        std::io::Write::write_all(&mut f, b"{\"slot\": 3, \"meth").unwrap();
        drop(f);
        let mut journal = Journal::open(&path, &plan).unwrap();
        assert_eq!(
            journal.done().len(),
            2,
            "the torn line is cut, the two trials kept"
        );
        let mut ran = Vec::new();
        let status = run(
            &plan,
            &mut journal,
            &mut policies(),
            &profile,
            &mut |_, _, e| ran.push(e.slot),
        )
        .unwrap();
        assert_eq!((status.done, status.total), (4, 4));
        assert_eq!(ran.len(), 2, "only the unfinished slots ran: {ran:?}");
        // Read beside the open journal (a writer's lock does not stop readers).
        let reopened = Journal::read(&path, &plan).unwrap();
        assert_eq!(reopened.len(), 4);
        let results = results(&plan, &reopened);
        assert_eq!(results.len(), 2);
        for r in &results {
            r.validate().unwrap();
            assert_eq!(r.trials.len(), 2);
        }
        // The two expert runs met the same instances with the same seeds: same metrics.
        assert_eq!(results[0].trials, results[1].trials);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_changed_policy_or_a_corrupt_journal_is_refused() {
        let dir = tempfile_dir("refuse");
        let plan = plan(1);
        let mut other = plan.clone();
        other.methods[1].identity.weights_hash = rb2_protocol::ids::Digest([7; 32]);
        let mut journal = Journal::open(&dir.join("a.journal"), &other).unwrap();
        let err = run(
            &other,
            &mut journal,
            &mut policies(),
            &LabProfile::lab_a(),
            &mut |_, _, _| {},
        );
        assert!(
            matches!(&err, Err(CampaignError::IdentityChanged { method }) if method == "expert-b"),
            "{err:?}"
        );
        let path = dir.join("b.journal");
        std::fs::write(&path, "not json\n{}\n").unwrap();
        assert!(matches!(
            Journal::open(&path, &plan),
            Err(journal::JournalError::Bad { line: 1, .. })
        ));
        let line = "{\"slot\":0,\"method\":\"nobody\",\"object\":0,\"position\":0,\"metric\":0.5,\"success\":false}\n";
        std::fs::write(&path, line).unwrap();
        assert!(Journal::open(&path, &plan).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn tempfile_dir(name: &str) -> std::path::PathBuf {
        let d =
            std::env::temp_dir().join(format!("rb2-lab-campaign-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }
}
