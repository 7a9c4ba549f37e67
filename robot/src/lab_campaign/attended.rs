//! A campaign on a real robot, with a person in the loop: before each trial the operator
//! places the object (shown the simulator's picture of the intended placement), after it
//! they read off the metric by the protocol's definition; at either point they may pause,
//! skip the trial for later, redo it, or abort the run — each with a reason, kept in the
//! operator log beside the trial journal, so what happened at the robot is on record.
//!
//! The runner is [`run_attended`]; the person is an [`Operator`] (the binary's is a terminal
//! prompt; tests script one). Finished trials go to the same journal as a simulated
//! campaign's, so status, resume after a crash and the results files work unchanged; a
//! skipped trial stays unfinished and runs on the next `rb2 campaign run`. The metric is the
//! operator's, never the backend's (a real robot cannot measure it).

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use rb2_protocol::task::{MetricDef, MetricKind, TaskInstance};
use serde::{Deserialize, Serialize};

use super::journal::{Journal, JournalEntry, JournalError};
use super::plan::CampaignPlan;
use super::{Status, status};
use crate::campaign::{CampaignError, episode_seed, run_episode};
use crate::env::Env;
use crate::policy::Policy;

/// One trial as the operator is asked about it.
pub struct Trial<'a> {
    pub slot: usize,
    /// Finished trials of the campaign so far, and all of them.
    pub done: usize,
    pub total: usize,
    pub method: &'a str,
    pub instance: &'a TaskInstance,
    /// The simulator's picture of the intended placement, if one was rendered.
    pub picture: Option<&'a Path>,
    pub metric: &'a MetricDef,
    /// Why the episode ended early (a safety stop, a lost link), after it.
    pub failure: Option<String>,
}

/// The operator's answer before a trial.
#[derive(Debug, Clone, PartialEq)]
pub enum Before {
    /// The object is placed: run the episode.
    Go,
    /// Stop for now; [`Operator::resume`] blocks until they are back.
    Pause(String),
    /// Leave this trial for a later run.
    Skip(String),
    /// End this run (resumable).
    Abort(String),
}

/// The operator's answer after a trial.
#[derive(Debug, Clone, PartialEq)]
pub enum After {
    /// The metric, read off by the protocol's definition.
    Metric(f64),
    /// Run the trial again (the object was knocked, the episode was disturbed).
    Redo(String),
    Skip(String),
    Abort(String),
}

/// A person at the robot.
pub trait Operator {
    fn before(&mut self, trial: &Trial) -> Result<Before, CampaignError>;
    /// Returns once the operator resumes after a pause.
    fn resume(&mut self) -> Result<(), CampaignError>;
    fn after(&mut self, trial: &Trial) -> Result<After, CampaignError>;
}

/// What the operator did besides finishing a trial, as one line of the operator log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorEvent {
    pub slot: usize,
    pub method: String,
    /// `pause`, `resume`, `skip`, `redo`, `abort` or `failed` (an episode that stopped early).
    pub event: String,
    pub reason: String,
    /// Seconds since the Unix epoch.
    pub at: u64,
}

/// The operator log: `CAMPAIGN.operator.jsonl` beside the journal, one event per line,
/// each flushed to disk before the run goes on.
pub struct OperatorLog {
    path: PathBuf,
    file: File,
}

impl OperatorLog {
    pub fn open(path: &Path) -> Result<OperatorLog, JournalError> {
        let file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|source| JournalError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        Ok(OperatorLog {
            path: path.to_path_buf(),
            file,
        })
    }

    pub fn append(&mut self, event: &OperatorEvent) -> Result<(), JournalError> {
        let io = |source| JournalError::Io {
            path: self.path.clone(),
            source,
        };
        let mut line = serde_json::to_vec(event).unwrap_or_default();
        line.push(b'\n');
        self.file.write_all(&line).map_err(io)?;
        self.file.sync_data().map_err(io)
    }

    /// Every event of the log at `path` (none if it does not exist yet).
    pub fn read(path: &Path) -> Result<Vec<OperatorEvent>, JournalError> {
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(source) => {
                return Err(JournalError::Io {
                    path: path.to_path_buf(),
                    source,
                });
            }
        };
        text.lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
            .map(|(i, l)| {
                serde_json::from_str(l).map_err(|e| JournalError::Bad {
                    path: path.to_path_buf(),
                    line: i + 1,
                    why: e.to_string(),
                })
            })
            .collect()
    }
}

/// How one trial ended.
enum Outcome {
    Done(f64),
    Skipped,
    Aborted(String),
}

/// How an attended run ended.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Attended {
    pub status: Status,
    /// Trials skipped in this run (they stay unfinished).
    pub skipped: usize,
    /// The operator's reason, if they aborted.
    pub aborted: Option<String>,
}

/// Whether `metric` is a reading of `def`: in [0, 1], and 0 or 1 for a binary metric.
pub fn check_metric(def: &MetricDef, metric: f64) -> Result<f64, String> {
    if !metric.is_finite() || !(0.0..=1.0).contains(&metric) {
        return Err(format!("{metric} is not in [0, 1]"));
    }
    if def.kind == MetricKind::Binary && metric != 0.0 && metric != 1.0 {
        return Err(format!("{} is 0 or 1, not {metric}", def.name));
    }
    Ok(metric)
}

fn now() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

/// Runs every unfinished slot of `plan` on `env` (a real robot's) with `policies`, the
/// operator placing each object and reading off each metric. `picture` renders the
/// intended placement of an instance (the simulator's first frame), if it can.
#[allow(clippy::too_many_arguments)]
pub fn run_attended(
    plan: &CampaignPlan,
    journal: &mut Journal,
    log: &mut OperatorLog,
    policies: &mut [Box<dyn Policy>],
    env: &mut dyn Env,
    operator: &mut dyn Operator,
    picture: &mut dyn FnMut(&TaskInstance) -> Option<PathBuf>,
    progress: &mut dyn FnMut(usize, usize, &JournalEntry),
) -> Result<Attended, CampaignError> {
    super::check_policies(plan, policies)?;
    let instances = plan.test_instances();
    let protocol = plan
        .protocol()
        .map_err(|e| CampaignError::Settings(e.to_string()))?;
    let total = plan.schedule.len();
    let mut skipped = 0;
    for (k, slot) in plan.schedule.iter().enumerate() {
        if journal.done().contains_key(&k) {
            continue;
        }
        let (instance, policy, method) = super::slot_parts(plan, &instances, policies, k, slot)?;
        let shown = picture(instance);
        let event = |event: &str, reason: String| OperatorEvent {
            slot: k,
            method: method.name.clone(),
            event: event.to_string(),
            reason,
            at: now(),
        };
        let mut trial = Trial {
            slot: k,
            done: journal.done().len(),
            total,
            method: &method.name,
            instance,
            picture: shown.as_deref(),
            metric: &protocol.metric,
            failure: None,
        };
        let outcome = 'trial: loop {
            trial.failure = None;
            match operator.before(&trial)? {
                Before::Go => {}
                Before::Pause(reason) => {
                    log.append(&event("pause", reason))?;
                    operator.resume()?;
                    log.append(&event("resume", String::new()))?;
                    continue 'trial;
                }
                Before::Skip(reason) => {
                    log.append(&event("skip", reason))?;
                    break 'trial Outcome::Skipped;
                }
                Before::Abort(reason) => {
                    log.append(&event("abort", reason.clone()))?;
                    break 'trial Outcome::Aborted(reason);
                }
            }
            // Every method meets instance i with the same seed (a real robot ignores it).
            let seed = episode_seed(plan.seed, slot.instance);
            if let Err(e) = run_episode(env, &mut **policy, instance, seed, false) {
                let why = e.to_string();
                log.append(&event("failed", why.clone()))?;
                trial.failure = Some(why);
            }
            match operator.after(&trial)? {
                After::Metric(m) => {
                    break 'trial Outcome::Done(
                        check_metric(&protocol.metric, m).map_err(CampaignError::Settings)?,
                    );
                }
                After::Redo(reason) => {
                    log.append(&event("redo", reason))?;
                }
                After::Skip(reason) => {
                    log.append(&event("skip", reason))?;
                    break 'trial Outcome::Skipped;
                }
                After::Abort(reason) => {
                    log.append(&event("abort", reason.clone()))?;
                    break 'trial Outcome::Aborted(reason);
                }
            }
        };
        let metric = match outcome {
            Outcome::Done(metric) => metric,
            Outcome::Skipped => {
                skipped += 1;
                continue;
            }
            Outcome::Aborted(reason) => {
                return Ok(Attended {
                    status: status(plan, journal.done()),
                    skipped,
                    aborted: Some(reason),
                });
            }
        };
        let entry = super::entry(plan, k, &method.name, instance, metric);
        journal.append(entry.clone())?;
        progress(journal.done().len(), total, &entry);
    }
    Ok(Attended {
        status: status(plan, journal.done()),
        skipped,
        aborted: None,
    })
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use std::collections::VecDeque;

    use super::*;
    use crate::env::{EnvConfig, SimEnv};
    use crate::policy::ExpertPolicy;
    use crate::profile::LabProfile;
    use rb2_protocol::task::Task;

    /// An operator who answers from a script and notes what they were shown.
    #[derive(Default)]
    struct Scripted {
        before: VecDeque<Before>,
        after: VecDeque<After>,
        resumed: usize,
        shown: Vec<(usize, String, Option<PathBuf>)>,
    }

    impl Operator for Scripted {
        fn before(&mut self, t: &Trial) -> Result<Before, CampaignError> {
            self.shown.push((
                t.slot,
                t.metric.name.to_string(),
                t.picture.map(Path::to_path_buf),
            ));
            Ok(self.before.pop_front().unwrap_or(Before::Go))
        }
        fn resume(&mut self) -> Result<(), CampaignError> {
            self.resumed += 1;
            Ok(())
        }
        fn after(&mut self, _t: &Trial) -> Result<After, CampaignError> {
            Ok(self.after.pop_front().unwrap_or(After::Metric(1.0)))
        }
    }

    fn plan() -> CampaignPlan {
        crate::lab_campaign::tests::expert_plan(Task::Insertion, &["a", "b"], 5, 2)
    }

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("rb2-attended-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn run(plan: &CampaignPlan, d: &Path, op: &mut Scripted) -> Result<Attended, CampaignError> {
        let mut journal = Journal::open(&d.join("c.journal"), plan).unwrap();
        let mut log = OperatorLog::open(&d.join("c.operator.jsonl")).unwrap();
        let mut policies: Vec<Box<dyn Policy>> =
            vec![Box::new(ExpertPolicy::new()), Box::new(ExpertPolicy::new())];
        let mut env = SimEnv::sim(
            LabProfile::lab_a(),
            EnvConfig {
                width: 8,
                height: 6,
                horizon: Some(3),
            },
        )
        .unwrap();
        let picture = d.join("placement.png");
        run_attended(
            plan,
            &mut journal,
            &mut log,
            &mut policies,
            &mut env,
            op,
            &mut |_| Some(picture.clone()),
            &mut |_, _, _| {},
        )
    }

    #[test]
    fn skips_redos_pauses_and_an_abort_are_journaled_with_their_reasons() {
        let plan = plan();
        let d = dir("events");
        let mut op = Scripted {
            // Slot 0: a pause, then go, and go again for the redo (the object is placed
            // anew); slot 1: skipped; slot 2: go; slot 3: abort.
            before: VecDeque::from([
                Before::Pause("coffee".into()),
                Before::Go,
                Before::Go,
                Before::Skip("object missing".into()),
                Before::Go,
                Before::Abort("end of shift".into()),
            ]),
            // Slot 0: redone once, then 1 (inserted); slot 2: 0.
            after: VecDeque::from([
                After::Redo("knocked the block".into()),
                After::Metric(1.0),
                After::Metric(0.0),
            ]),
            ..Scripted::default()
        };
        let out = run(&plan, &d, &mut op).unwrap();
        assert_eq!(out.aborted.as_deref(), Some("end of shift"));
        assert_eq!((out.status.done, out.skipped, op.resumed), (2, 1, 1));
        // The operator saw the protocol's metric and the placement picture every time.
        assert!(
            op.shown
                .iter()
                .all(|(_, m, p)| m == "inserted" && p.is_some())
        );
        let done = Journal::read(&d.join("c.journal"), &plan).unwrap();
        assert_eq!(done[&0].metric, 1.0);
        assert!(done[&0].success);
        assert_eq!(done[&2].metric, 0.0);
        assert!(!done.contains_key(&1) && !done.contains_key(&3));
        let events: Vec<(usize, String, String)> = OperatorLog::read(&d.join("c.operator.jsonl"))
            .unwrap()
            .into_iter()
            .map(|e| (e.slot, e.event, e.reason))
            .collect();
        let want = [
            (0, "pause", "coffee"),
            (0, "resume", ""),
            (0, "redo", "knocked the block"),
            (1, "skip", "object missing"),
            (3, "abort", "end of shift"),
        ];
        assert_eq!(events.len(), want.len(), "{events:?}");
        for ((slot, event, reason), (ws, we, wr)) in events.iter().zip(want) {
            assert_eq!((*slot, event.as_str(), reason.as_str()), (ws, we, wr));
        }

        // The next run picks up the skipped and the aborted slots, nothing else.
        let mut op = Scripted::default();
        let out = run(&plan, &d, &mut op).unwrap();
        assert_eq!(
            (out.status.done, out.status.total, out.aborted),
            (4, 4, None)
        );
        let asked: Vec<usize> = op.shown.iter().map(|(s, _, _)| *s).collect();
        assert_eq!(asked, [1, 3]);
    }

    #[test]
    fn a_metric_the_protocol_does_not_allow_is_refused() {
        let plan = plan();
        let d = dir("metric");
        for bad in [0.5, -0.1, f64::NAN] {
            let mut op = Scripted {
                after: VecDeque::from([After::Metric(bad)]),
                ..Scripted::default()
            };
            // Insertion's metric is binary: 0.5 is no reading of it.
            let err = run(&plan, &d, &mut op).unwrap_err().to_string();
            assert!(
                err.contains("inserted") || err.contains("not in [0, 1]"),
                "{err}"
            );
        }
        assert!(
            Journal::read(&d.join("c.journal"), &plan)
                .unwrap()
                .is_empty()
        );
    }
}
