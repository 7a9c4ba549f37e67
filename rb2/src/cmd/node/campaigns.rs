//! The campaign runner `rb2 node` plugs into its node (`rb2_node::campaigns`): each campaign
//! handed over runs on a thread of its own through the same code as `rb2 campaign run`
//! (journaled, so a restarted node resumes it), and each method's EvalRun is signed into the
//! lab's feed as soon as its last trial is done.
//!
//! Which methods were signed is kept in `CAMPAIGN.json.submitted` (one name per line, synced),
//! so a node restarted mid-campaign signs each method once; a second hand-over of a campaign
//! that is running is refused.

use std::collections::BTreeSet;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use rb2_node::campaigns::{CampaignProgress, CampaignRunner, CampaignState, MethodProgress};
use rb2_node::daemon::Shared;
use rb2_robot::lab_campaign::plan::CampaignPlan;

use crate::cmd::sim::campaign::{finished_results, journal_path, read_plan, run_plan};

/// Runs campaigns on the bundled simulator under each plan's profile.
pub struct SimRunner {
    /// Device for learned policies: auto, cpu or cuda.
    pub device: String,
    pub runtime: tokio::runtime::Handle,
}

impl CampaignRunner for SimRunner {
    fn start(&self, node: Arc<Shared>, file: PathBuf) -> Result<(), String> {
        let plan = read_plan(&file).map_err(|e| format!("{e:#}"))?;
        if plan.backend != "sim" {
            return Err(format!(
                "backend {:?} is not available in this build",
                plan.backend
            ));
        }
        let done = done_per_method(&plan, &file).map_err(|e| format!("{e:#}"))?;
        let submitted = read_submitted(&file).map_err(|e| format!("{e:#}"))?;
        let progress = Progress::new(&plan, done, &submitted);
        if !node
            .campaigns
            .claim(progress.snapshot(CampaignState::Running))
        {
            return Err(format!("campaign {} is running already", plan.campaign));
        }
        let (device, rt) = (self.device.clone(), self.runtime.clone());
        let thread = std::thread::Builder::new()
            .name(format!("campaign {}", plan.campaign))
            .spawn(move || {
                let mut progress = progress;
                let state = match run(&node, &rt, &plan, &file, &device, &mut progress, submitted)
                {
                    Ok(()) => CampaignState::Finished,
                    Err(e) => {
                        tracing::error!(campaign = %plan.campaign, error = %format!("{e:#}"), "campaign stopped");
                        CampaignState::Failed(format!("{e:#}"))
                    }
                };
                node.campaigns.update(progress.snapshot(state));
            });
        thread
            .map(|_| ())
            .map_err(|e| format!("starting the campaign thread: {e}"))
    }
}

/// A campaign's counters while it runs.
struct Progress {
    campaign: String,
    task: rb2_protocol::task::Task,
    profile: String,
    methods: Vec<MethodProgress>,
    started: Instant,
    done_at_start: usize,
}

impl Progress {
    fn new(plan: &CampaignPlan, done: Vec<usize>, submitted: &BTreeSet<String>) -> Progress {
        let methods: Vec<MethodProgress> = plan
            .methods
            .iter()
            .zip(done)
            .map(|(m, done)| MethodProgress {
                name: m.name.clone(),
                done,
                total: plan.instances,
                submitted: submitted.contains(&m.name),
            })
            .collect();
        let done_at_start = methods.iter().map(|m| m.done).sum();
        Progress {
            campaign: plan.campaign.clone(),
            task: plan.task,
            profile: plan.profile.clone(),
            methods,
            started: Instant::now(),
            done_at_start,
        }
    }

    fn snapshot(&self, state: CampaignState) -> CampaignProgress {
        let done: usize = self.methods.iter().map(|m| m.done).sum();
        let total: usize = self.methods.iter().map(|m| m.total).sum();
        let ran = done - self.done_at_start.min(done);
        let eta_s = (ran > 0).then(|| {
            let per = self.started.elapsed().as_secs_f64() / ran as f64;
            (per * (total - done) as f64).round() as u64
        });
        CampaignProgress {
            campaign: self.campaign.clone(),
            task: self.task,
            profile: self.profile.clone(),
            done,
            total,
            methods: self.methods.clone(),
            eta_s,
            state,
        }
    }
}

fn run(
    node: &Arc<Shared>,
    rt: &tokio::runtime::Handle,
    plan: &CampaignPlan,
    file: &Path,
    device: &str,
    progress: &mut Progress,
    mut submitted: BTreeSet<String>,
) -> anyhow::Result<()> {
    // Methods finished before a restart first.
    submit_finished(node, rt, plan, file, &mut submitted, progress)?;
    let mut failed: Option<anyhow::Error> = None;
    run_plan(plan, file, device, &mut |_, _, method, _| {
        if let Some(m) = progress.methods.iter_mut().find(|m| m.name == method) {
            m.done += 1;
            let finished = m.done == m.total;
            node.campaigns
                .update(progress.snapshot(CampaignState::Running));
            if finished && failed.is_none() {
                failed = submit_finished(node, rt, plan, file, &mut submitted, progress).err();
            }
        }
    })?;
    if let Some(e) = failed {
        return Err(e);
    }
    submit_finished(node, rt, plan, file, &mut submitted, progress)
}

/// Signs every finished, not yet signed method's results through the node.
fn submit_finished(
    node: &Arc<Shared>,
    rt: &tokio::runtime::Handle,
    plan: &CampaignPlan,
    file: &Path,
    submitted: &mut BTreeSet<String>,
    progress: &mut Progress,
) -> anyhow::Result<()> {
    for r in finished_results(plan, file)? {
        if submitted.contains(&r.method.name) {
            continue;
        }
        let bodies = {
            let st = node
                .state
                .lock()
                .map_err(|_| anyhow::anyhow!("the node's state is poisoned"))?;
            rb2_store::submit::bodies_for(&r, &st.ledger)
                .with_context(|| format!("submitting {}", r.method.name))?
        };
        let records = rt.block_on(rb2_node::daemon::author_and_publish(node, bodies))?;
        mark_submitted(file, &r.method.name)?;
        tracing::info!(campaign = %plan.campaign, method = %r.method.name, records = records.len(), "signed a finished method");
        submitted.insert(r.method.name.clone());
        if let Some(m) = progress
            .methods
            .iter_mut()
            .find(|m| m.name == r.method.name)
        {
            m.submitted = true;
        }
        node.campaigns
            .update(progress.snapshot(CampaignState::Running));
    }
    Ok(())
}

/// Finished trials per method, in plan order, from the journal.
fn done_per_method(plan: &CampaignPlan, file: &Path) -> anyhow::Result<Vec<usize>> {
    let done = rb2_robot::lab_campaign::journal::Journal::read(&journal_path(file), plan)?;
    let st = rb2_robot::lab_campaign::status(plan, &done);
    Ok(st.methods.into_iter().map(|(_, done, _)| done).collect())
}

fn submitted_path(file: &Path) -> PathBuf {
    let mut p = file.as_os_str().to_owned();
    p.push(".submitted");
    PathBuf::from(p)
}

fn read_submitted(file: &Path) -> anyhow::Result<BTreeSet<String>> {
    let path = submitted_path(file);
    match std::fs::read_to_string(&path) {
        // A torn last line (no newline) is a name whose signing was not recorded: it is
        // signed again, which the board counts once.
        Ok(text) => Ok(text
            .split_inclusive('\n')
            .filter_map(|l| l.strip_suffix('\n'))
            .map(str::to_owned)
            .collect()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(BTreeSet::new()),
        Err(e) => Err(e).with_context(|| format!("reading {}", path.display())),
    }
}

fn mark_submitted(file: &Path, method: &str) -> anyhow::Result<()> {
    let path = submitted_path(file);
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .with_context(|| format!("opening {}", path.display()))?;
    f.write_all(format!("{method}\n").as_bytes())?;
    f.sync_data()?;
    Ok(())
}
