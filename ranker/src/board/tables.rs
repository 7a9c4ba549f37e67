//! The statistics of the board: local rankings per (lab, task, campaign) and the global
//! Plackett-Luce fits per task and overall, computed with `local` and `global` and keyed by
//! method and lab ids (hex) so equal names of different methods never collide.
//!
//! A failing fit never sinks the board: the fits are tried all at once (one bootstrap draw
//! shared by every scope) and, if any scope fails, one scope at a time, so every scope that
//! can be fitted is, and the others carry their error.

use std::collections::BTreeMap;

use rand::SeedableRng;
use rb2_protocol::ids::{LabId, MethodId};
use rb2_protocol::task::Task;

use super::samples::Samples;
use crate::global::{ChaCha8Rng, GlobalOptions, GlobalRanking, Npseudo, global_rankings_with};
use crate::hsd::CriticalCache;
use crate::local::{LocalRanking, MethodTrials, local_ranking_cached};
use crate::version::RankingVersion;

/// Lab-cluster bootstrap replicates of the ranked board (part of the algorithm version).
pub const BOOTSTRAP_REPLICATES: usize = 200;

/// Scope name of the ranking over all tasks (as in `global`).
pub const OVERALL: &str = "all";

/// One (lab, task, campaign) group: the local ranking or why there is none.
pub(crate) struct LocalResult {
    pub task: Task,
    pub lab: LabId,
    pub campaign: String,
    pub ranking: Result<LocalRanking, String>,
}

/// Memo of local rankings between derivations, keyed by a digest of everything a local
/// ranking depends on (ranking version, alpha, task, lab, campaign, each method's id and metric bits). A node
/// that re-derives after every new record recomputes only the groups that changed; the board
/// is the same with or without it.
#[derive(Debug, Clone, Default)]
pub struct LocalCache {
    map: BTreeMap<[u8; 32], Result<LocalRanking, String>>,
    /// Studentized range distributions and critical values by group shape: most groups of a
    /// federation share a few (k, df), and preparing one costs milliseconds.
    critical: CriticalCache,
}

impl LocalCache {
    pub fn len(&self) -> usize {
        self.map.len()
    }
    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }
}

fn group_key(
    version: RankingVersion,
    alpha: f64,
    task: Task,
    lab: &LabId,
    campaign: &str,
    methods: &BTreeMap<MethodId, Vec<f64>>,
) -> [u8; 32] {
    let mut h = blake3::Hasher::new();
    h.update(b"RB2BOARD-LOCAL\0");
    h.update(&version.number().to_le_bytes());
    h.update(&alpha.to_bits().to_le_bytes());
    h.update(&[task.code()]);
    h.update(lab.as_bytes());
    h.update(&(campaign.len() as u64).to_le_bytes());
    h.update(campaign.as_bytes());
    for (m, values) in methods {
        h.update(m.as_bytes());
        h.update(&(values.len() as u64).to_le_bytes());
        for v in values {
            h.update(&v.to_bits().to_le_bytes());
        }
    }
    *h.finalize().as_bytes()
}

/// Local rankings of every (task, lab, campaign) group of counted runs (`samples`, in that
/// order); the cache keeps exactly the groups of this derivation afterwards.
pub(crate) fn local_results(
    samples: &Samples,
    version: RankingVersion,
    alpha: f64,
    cache: &mut LocalCache,
) -> Vec<LocalResult> {
    let mut used = BTreeMap::new();
    let out = samples
        .groups
        .iter()
        .map(|g| {
            let key = group_key(version, alpha, g.task, &g.lab, &g.campaign, &g.methods);
            let ranking = match cache.map.get(&key) {
                Some(r) => r.clone(),
                None => {
                    let trials: Vec<MethodTrials> = g
                        .methods
                        .iter()
                        .map(|(m, v)| MethodTrials::new(m.to_hex(), v.clone()))
                        .collect();
                    local_ranking_cached(
                        &g.lab.to_hex(),
                        g.task.name(),
                        &g.campaign,
                        &trials,
                        alpha,
                        version,
                        &mut cache.critical,
                    )
                    .map_err(|e| e.to_string())
                }
            };
            used.insert(key, ranking.clone());
            LocalResult {
                task: g.task,
                lab: g.lab,
                campaign: g.campaign.clone(),
                ranking,
            }
        })
        .collect();
    cache.map = used;
    out
}

/// The local ranking restricted to the methods `keep` accepts (their local ranks, hence their
/// tie groups, unchanged): the partial ranking the global fit sees.
pub(crate) fn restrict(local: &LocalRanking, keep: impl Fn(&MethodId) -> bool) -> LocalRanking {
    let mut out = local.clone();
    out.entries
        .retain(|e| e.method.parse::<MethodId>().is_ok_and(|m| keep(&m)));
    out
}

fn rng_for(seed: &[u8; 32], label: &str) -> ChaCha8Rng {
    let mut h = blake3::Hasher::new();
    h.update(b"RB2BOARD-RNG\0");
    h.update(seed);
    h.update(label.as_bytes());
    ChaCha8Rng::from_seed(*h.finalize().as_bytes())
}

/// Global rankings by scope (task name or `OVERALL`). Local rankings with fewer than two
/// methods carry no comparison and are left out; a scope with none is absent.
pub(crate) fn global_fits(
    version: RankingVersion,
    locals: &[LocalRanking],
    alpha: f64,
    bootstrap: usize,
    seed: &[u8; 32],
) -> BTreeMap<String, Result<GlobalRanking, String>> {
    let locals: Vec<LocalRanking> = locals
        .iter()
        .filter(|l| l.entries.len() >= 2)
        .cloned()
        .collect();
    let mut out = BTreeMap::new();
    if locals.is_empty() {
        return out;
    }
    let opts = GlobalOptions {
        alpha,
        npseudo: Npseudo::Auto,
        bootstrap,
    };
    if let Ok(rep) = global_rankings_with(&locals, &opts, &mut rng_for(seed, "all scopes"), version)
    {
        for t in rep.tasks {
            out.insert(t.scope.clone(), Ok(t));
        }
        out.insert(OVERALL.to_string(), Ok(rep.overall));
        return out;
    }
    let mut tasks: Vec<&str> = locals.iter().map(|l| l.task.as_str()).collect();
    tasks.sort_unstable();
    tasks.dedup();
    for task in tasks {
        let ls: Vec<LocalRanking> = locals.iter().filter(|l| l.task == task).cloned().collect();
        let r = global_rankings_with(&ls, &opts, &mut rng_for(seed, task), version)
            .map_err(|e| e.to_string())
            .and_then(|rep| {
                rep.tasks
                    .into_iter()
                    .next()
                    .ok_or_else(|| "no ranking".to_string())
            });
        out.insert(task.to_string(), r);
    }
    // The overall scope alone: every local ranking relabelled into one pseudo-task.
    let relabelled: Vec<LocalRanking> = locals
        .iter()
        .map(|l| LocalRanking {
            task: OVERALL.to_string(),
            ..l.clone()
        })
        .collect();
    let r = global_rankings_with(&relabelled, &opts, &mut rng_for(seed, OVERALL), version)
        .map(|rep| rep.overall)
        .map_err(|e| e.to_string());
    out.insert(OVERALL.to_string(), r);
    out
}
