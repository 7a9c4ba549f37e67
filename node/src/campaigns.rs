//! Campaigns the node runs for its lab: their progress (served on the page and at
//! `GET /api/campaigns` on the admin surface), and the hook a campaign runner plugs into.
//!
//! Why a hook: running a campaign needs the simulator and the baselines (rb2-robot, tch),
//! which the federation-only node does not link. The `rb2` binary registers a
//! [`CampaignRunner`] when it has them; the node then takes campaigns from its config, from
//! `rb2 node --campaign`, and from `POST /api/campaigns`, and keeps each one's progress here.
//! Without a runner, handing the node a campaign is a clear error, not a silent no-op.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Arc, OnceLock, RwLock};

use rb2_protocol::task::Task;
use serde::{Deserialize, Serialize};

use crate::daemon::Shared;

/// Where a campaign stands.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CampaignState {
    Running,
    Finished,
    /// Stopped by an error (the journal keeps every finished trial: hand it over again to
    /// resume).
    Failed(String),
}

/// One method of a running campaign.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct MethodProgress {
    pub name: String,
    pub done: usize,
    pub total: usize,
    /// Its EvalRun is signed into the lab's feed.
    pub submitted: bool,
}

/// A campaign's progress, as the page shows it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignProgress {
    pub campaign: String,
    pub task: Task,
    pub profile: String,
    pub done: usize,
    pub total: usize,
    pub methods: Vec<MethodProgress>,
    /// Seconds left at the pace of this run's trials so far (none before the first).
    pub eta_s: Option<u64>,
    pub state: CampaignState,
}

/// Runs campaigns for a node (the binary's, with the simulator and the baselines).
pub trait CampaignRunner: Send + Sync {
    /// Checks the campaign file and starts running it in the background; returns at once.
    /// The runner reports progress through `node.campaigns.update`.
    fn start(&self, node: Arc<Shared>, file: PathBuf) -> Result<(), String>;
}

/// The node's campaigns: the runner, if any, and every campaign's last progress.
#[derive(Default)]
pub struct Campaigns {
    runner: OnceLock<Arc<dyn CampaignRunner>>,
    progress: RwLock<BTreeMap<String, CampaignProgress>>,
}

impl Campaigns {
    /// Registers the runner (once; a second call is refused with `false`).
    pub fn set_runner(&self, runner: Arc<dyn CampaignRunner>) -> bool {
        self.runner.set(runner).is_ok()
    }

    /// Hands `file` to the runner.
    pub fn start(node: &Arc<Shared>, file: PathBuf) -> Result<(), String> {
        let runner = node.campaigns.runner.get().cloned().ok_or_else(|| {
            "this node cannot run campaigns: its rb2 was built without the simulator".to_owned()
        })?;
        runner.start(node.clone(), file)
    }

    /// Records `p` as its campaign's latest progress.
    pub fn update(&self, p: CampaignProgress) {
        if let Ok(mut m) = self.progress.write() {
            m.insert(p.campaign.clone(), p);
        }
    }

    /// Claims `campaign` for a new run: false when one is running already.
    pub fn claim(&self, p: CampaignProgress) -> bool {
        let Ok(mut m) = self.progress.write() else {
            return false;
        };
        if m.get(&p.campaign)
            .is_some_and(|old| old.state == CampaignState::Running)
        {
            return false;
        }
        m.insert(p.campaign.clone(), p);
        true
    }

    /// Every campaign handed to this node since it started, by campaign id.
    pub fn list(&self) -> Vec<CampaignProgress> {
        self.progress
            .read()
            .map(|m| m.values().cloned().collect())
            .unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn progress(state: CampaignState) -> CampaignProgress {
        CampaignProgress {
            campaign: "c1".into(),
            task: Task::Pouring,
            profile: "lab-a".into(),
            done: 0,
            total: 4,
            methods: Vec::new(),
            eta_s: None,
            state,
        }
    }

    #[test]
    fn a_running_campaign_cannot_be_claimed_twice_and_a_finished_one_can() {
        let c = Campaigns::default();
        assert!(c.claim(progress(CampaignState::Running)));
        assert!(!c.claim(progress(CampaignState::Running)));
        c.update(progress(CampaignState::Failed("disk full".into())));
        assert!(c.claim(progress(CampaignState::Running)));
        assert_eq!(c.list().len(), 1);
    }
}
