//! Power analysis for a board (`rb2 plan`): how many more test trials per lab, and how many
//! more labs, the board would need to separate method A from method B — for a lab deciding
//! whether a campaign is worth running.
//!
//! **"Separated"** is the board's own decision: each (lab, campaign) group's local ranking
//! (Tukey-Kramer HSD over every method the group ran, at the federation's alpha and ranking
//! version), restricted to the methods the board ranks on the task, then the task's
//! Plackett-Luce fit with the board's pseudo-ranking rule, and the Holm-adjusted Wald test of
//! A against B over every pair of the task's methods (`global::pair_decision`). A replicate
//! counts when that test is below alpha, whichever way round: the question is whether the
//! board can tell the two apart at all (`a_ahead` says how often A was the one ahead).
//!
//! **Simulation: seeded resampling of the board's own trials**, not fitted per-method rates.
//! Each added trial of method m at lab l is drawn with replacement from l's observed test
//! metrics of m; an added lab is a copy of an existing lab (drawn uniformly from the groups
//! that ran both A and B), whose trials are drawn from that lab's observations, as many per
//! method as it ran plus the added trials. Why resampling: it keeps what RB2 is about — each
//! lab's own offsets (labs differ in raw scores; only their rankings are pooled) — and it
//! works the same for binary success and for fractional metrics (pouring) with no model of
//! the metric's distribution; new labs are drawn the way the board's lab-cluster bootstrap
//! draws labs. Its limits, said plainly: it is a plug-in analysis that takes the observed
//! results as the truth (a method that never succeeded at a lab never succeeds there in the
//! simulation, and a difference seen by chance is taken as real), and new labs are only as
//! varied as the labs already on the board. The existing trials are kept: each simulated
//! board is the current one plus the additions.
//!
//! For every point of the grid (added trials per method in each lab's group × added labs),
//! `simulations` boards are drawn; the power is the share separated, with its Monte-Carlo
//! standard error sqrt(p (1 − p) / n). A point with no additions is the current board
//! itself (power 0 or 1, computed once). Each point draws from its own ChaCha8 stream derived
//! from (seed, added trials, added labs), so a point's result does not depend on the rest of
//! the grid, and the same seed gives the same plan, bit for bit.

use std::collections::BTreeSet;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use thiserror::Error;

use crate::global::{Npseudo, PairDecision, pair_decision};
use crate::hsd::CriticalCache;
use crate::local::{LocalRanking, MethodTrials, local_ranking_cached};
use crate::version::RankingVersion;

/// Most simulated boards per grid point.
pub const MAX_SIMULATIONS: usize = 100_000;
/// Most values on either axis of the grid.
pub const MAX_GRID: usize = 64;
/// Largest number of added trials per method and lab.
pub const MAX_ADDED_TRIALS: usize = 100_000;
/// Largest number of added labs.
pub const MAX_ADDED_LABS: usize = 1_000;

/// One (lab, campaign) group of the task: every method it ran, with its test metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct PowerGroup {
    pub lab: String,
    pub campaign: String,
    pub methods: Vec<MethodTrials>,
}

/// What to plan for: one task's groups and the board's rules.
#[derive(Debug, Clone, PartialEq)]
pub struct PowerInput {
    pub task: String,
    pub groups: Vec<PowerGroup>,
    /// The methods the board ranks on the task (others are ranked locally, then left out of
    /// the global fit, as the board does with pending methods).
    pub ranked: BTreeSet<String>,
    pub a: String,
    pub b: String,
    /// Family-wise level of the local HSDs and of the global Holm-Wald tests.
    pub alpha: f64,
    pub version: RankingVersion,
}

/// How to plan.
#[derive(Debug, Clone, PartialEq)]
pub struct PowerOptions {
    /// Target power.
    pub power: f64,
    /// Simulated boards per grid point.
    pub simulations: usize,
    /// Added test trials per method in each (lab, campaign) group, new labs' included.
    pub added_trials: Vec<usize>,
    /// Added labs.
    pub added_labs: Vec<usize>,
    pub seed: u64,
}

impl Default for PowerOptions {
    fn default() -> Self {
        PowerOptions {
            power: 0.8,
            simulations: 100,
            added_trials: vec![0, 10, 30, 100],
            added_labs: vec![0, 1, 2, 4, 8, 16],
            seed: 0,
        }
    }
}

/// Why no plan can be made.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PowerError {
    #[error("method {0:?} is not ranked on this task's board")]
    NotRanked(String),
    #[error("method A and method B are the same method ({0:?})")]
    SameMethod(String),
    #[error("no lab ran both {a:?} and {b:?} on this task: there is no lab to draw new labs from")]
    NoSharedLab { a: String, b: String },
    #[error("alpha must be in (0, 1), got {0}")]
    BadAlpha(f64),
    #[error("the target power must be in (0, 1), got {0}")]
    BadPower(f64),
    #[error("simulations must be between 1 and {MAX_SIMULATIONS}, got {0}")]
    BadSimulations(usize),
    #[error("{axis}: {why}")]
    BadGrid { axis: &'static str, why: String },
    #[error("the current board's decision between A and B cannot be computed: {0}")]
    Current(String),
}

/// One grid point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PowerPoint {
    pub added_trials: usize,
    pub added_labs: usize,
    pub simulations: usize,
    /// Simulated boards on which A and B were separated.
    pub separated: usize,
    /// Of those, how many had A ahead.
    pub a_ahead: usize,
    /// Simulated boards whose task fit failed (counted as not separated).
    pub failed: usize,
    /// `separated / simulations`.
    pub power: f64,
    /// Monte-Carlo standard error of `power`.
    pub mc_se: f64,
    pub reaches_target: bool,
}

/// For one number of added labs, the fewest added trials on the grid that reach the target.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Frontier {
    pub added_labs: usize,
    /// None: not reached within the grid.
    pub added_trials: Option<usize>,
}

/// The plan.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PowerPlan {
    pub task: String,
    pub a: String,
    pub b: String,
    pub alpha: f64,
    pub target_power: f64,
    pub simulations: usize,
    pub seed: u64,
    /// The decision on the board as it is.
    pub current: PairDecision,
    /// Groups on the task now, and those new labs are drawn from (lab, campaign).
    pub groups: usize,
    pub templates: Vec<(String, String)>,
    /// Row-major: added labs outer, added trials inner, each ascending.
    pub points: Vec<PowerPoint>,
    /// One entry per added-labs value.
    pub frontier: Vec<Frontier>,
    /// Fewest added trials per lab reaching the target with no new lab (None: not on the grid
    /// or 0 not on the labs axis).
    pub trials_only: Option<usize>,
    /// Fewest added labs reaching the target with no added trials.
    pub labs_only: Option<usize>,
}

fn check_axis(axis: &'static str, v: &[usize], max: usize) -> Result<Vec<usize>, PowerError> {
    let bad = |why: String| PowerError::BadGrid { axis, why };
    if v.is_empty() {
        return Err(bad("no values given".into()));
    }
    if v.len() > MAX_GRID {
        return Err(bad(format!("{} values, at most {MAX_GRID}", v.len())));
    }
    if let Some(x) = v.iter().find(|&&x| x > max) {
        return Err(bad(format!("{x} is above the limit of {max}")));
    }
    let mut out = v.to_vec();
    out.sort_unstable();
    out.dedup();
    Ok(out)
}

/// The RNG stream of one grid point.
fn point_rng(seed: u64, trials: usize, labs: usize) -> ChaCha8Rng {
    let mut h = blake3::Hasher::new();
    h.update(b"RB2PLAN\0");
    h.update(&seed.to_le_bytes());
    h.update(&(trials as u64).to_le_bytes());
    h.update(&(labs as u64).to_le_bytes());
    ChaCha8Rng::from_seed(*h.finalize().as_bytes())
}

/// `n` values drawn with replacement from `from` (never empty: a method in a group has run
/// at least one test trial).
fn draw<R: Rng>(rng: &mut R, from: &[f64], n: usize, out: &mut Vec<f64>) {
    if from.is_empty() {
        return;
    }
    out.extend((0..n).map(|_| from[rng.gen_range(0..from.len())]));
}

/// One simulated board's local rankings, restricted as the board restricts them.
fn locals_of(
    input: &PowerInput,
    groups: &[(String, String, Vec<MethodTrials>)],
    cache: &mut CriticalCache,
) -> Vec<LocalRanking> {
    groups
        .iter()
        .filter_map(|(lab, campaign, trials)| {
            // A group whose local ranking fails is left off, as the board lists it under
            // local failures.
            let mut l = local_ranking_cached(
                lab,
                &input.task,
                campaign,
                trials,
                input.alpha,
                input.version,
                cache,
            )
            .ok()?;
            l.entries.retain(|e| input.ranked.contains(&e.method));
            (l.entries.len() >= 2).then_some(l)
        })
        .collect()
}

fn decide(input: &PowerInput, locals: &[LocalRanking]) -> Result<Option<PairDecision>, String> {
    if locals.is_empty() {
        return Ok(None);
    }
    pair_decision(
        locals,
        &input.a,
        &input.b,
        input.alpha,
        Npseudo::Auto,
        input.version,
    )
    .map_err(|e| e.to_string())
}

/// Simulate the grid. Pure: the same input, options and seed give the same plan.
pub fn plan(input: &PowerInput, opts: &PowerOptions) -> Result<PowerPlan, PowerError> {
    if !(input.alpha > 0.0 && input.alpha < 1.0) {
        return Err(PowerError::BadAlpha(input.alpha));
    }
    if !(opts.power > 0.0 && opts.power < 1.0) {
        return Err(PowerError::BadPower(opts.power));
    }
    if opts.simulations == 0 || opts.simulations > MAX_SIMULATIONS {
        return Err(PowerError::BadSimulations(opts.simulations));
    }
    if input.a == input.b {
        return Err(PowerError::SameMethod(input.a.clone()));
    }
    for m in [&input.a, &input.b] {
        if !input.ranked.contains(m) {
            return Err(PowerError::NotRanked(m.clone()));
        }
    }
    let trials_axis = check_axis("added trials", &opts.added_trials, MAX_ADDED_TRIALS)?;
    let labs_axis = check_axis("added labs", &opts.added_labs, MAX_ADDED_LABS)?;

    // Groups in a fixed order, methods by name: the draws do not depend on the caller's order.
    let mut groups: Vec<(String, String, Vec<MethodTrials>)> = input
        .groups
        .iter()
        .map(|g| {
            let mut ms: Vec<MethodTrials> = g
                .methods
                .iter()
                .filter(|m| !m.values.is_empty())
                .cloned()
                .collect();
            ms.sort_by(|x, y| x.method.cmp(&y.method));
            (g.lab.clone(), g.campaign.clone(), ms)
        })
        .filter(|(_, _, ms)| !ms.is_empty())
        .collect();
    groups.sort_by(|x, y| (&x.0, &x.1).cmp(&(&y.0, &y.1)));
    let has = |ms: &[MethodTrials], m: &str| ms.iter().any(|t| t.method == m);
    let templates: Vec<usize> = (0..groups.len())
        .filter(|&i| has(&groups[i].2, &input.a) && has(&groups[i].2, &input.b))
        .collect();

    let mut cache = CriticalCache::default();
    let current = decide(input, &locals_of(input, &groups, &mut cache))
        .map_err(PowerError::Current)?
        .ok_or_else(|| {
            PowerError::Current(format!(
                "no local ranking compares {:?} or {:?} with another ranked method",
                input.a, input.b
            ))
        })?;
    if templates.is_empty() && labs_axis.iter().any(|&l| l > 0) {
        return Err(PowerError::NoSharedLab {
            a: input.a.clone(),
            b: input.b.clone(),
        });
    }

    let mut points = Vec::with_capacity(trials_axis.len() * labs_axis.len());
    for &labs in &labs_axis {
        for &trials in &trials_axis {
            points.push(if trials == 0 && labs == 0 {
                let s = usize::from(current.separated);
                let a_ahead =
                    usize::from(current.separated && current.ahead.as_ref() == Some(&input.a));
                point(trials, labs, 1, s, a_ahead, 0, opts.power)
            } else {
                simulate_point(input, &groups, &templates, trials, labs, opts, &mut cache)
            });
        }
    }
    let frontier: Vec<Frontier> = labs_axis
        .iter()
        .map(|&labs| Frontier {
            added_labs: labs,
            added_trials: points
                .iter()
                .filter(|p| p.added_labs == labs && p.reaches_target)
                .map(|p| p.added_trials)
                .min(),
        })
        .collect();
    let trials_only = frontier
        .iter()
        .find(|f| f.added_labs == 0)
        .and_then(|f| f.added_trials);
    let labs_only = points
        .iter()
        .filter(|p| p.added_trials == 0 && p.reaches_target)
        .map(|p| p.added_labs)
        .min();
    Ok(PowerPlan {
        task: input.task.clone(),
        a: input.a.clone(),
        b: input.b.clone(),
        alpha: input.alpha,
        target_power: opts.power,
        simulations: opts.simulations,
        seed: opts.seed,
        current,
        groups: groups.len(),
        templates: templates
            .iter()
            .map(|&i| (groups[i].0.clone(), groups[i].1.clone()))
            .collect(),
        points,
        frontier,
        trials_only,
        labs_only,
    })
}

fn point(
    added_trials: usize,
    added_labs: usize,
    simulations: usize,
    separated: usize,
    a_ahead: usize,
    failed: usize,
    target: f64,
) -> PowerPoint {
    let power = separated as f64 / simulations as f64;
    PowerPoint {
        added_trials,
        added_labs,
        simulations,
        separated,
        a_ahead,
        failed,
        power,
        mc_se: (power * (1.0 - power) / simulations as f64).sqrt(),
        reaches_target: power >= target,
    }
}

fn simulate_point(
    input: &PowerInput,
    groups: &[(String, String, Vec<MethodTrials>)],
    templates: &[usize],
    trials: usize,
    labs: usize,
    opts: &PowerOptions,
    cache: &mut CriticalCache,
) -> PowerPoint {
    let mut rng = point_rng(opts.seed, trials, labs);
    let (mut separated, mut a_ahead, mut failed) = (0, 0, 0);
    let mut sim: Vec<(String, String, Vec<MethodTrials>)> = Vec::with_capacity(groups.len() + labs);
    for _ in 0..opts.simulations {
        sim.clear();
        for (lab, campaign, ms) in groups {
            let ms = ms
                .iter()
                .map(|m| {
                    let mut v = Vec::with_capacity(m.values.len() + trials);
                    v.extend_from_slice(&m.values);
                    draw(&mut rng, &m.values, trials, &mut v);
                    MethodTrials::new(m.method.clone(), v)
                })
                .collect();
            sim.push((lab.clone(), campaign.clone(), ms));
        }
        for j in 0..labs {
            let (lab, campaign, ms) = &groups[templates[rng.gen_range(0..templates.len())]];
            let ms = ms
                .iter()
                .map(|m| {
                    let mut v = Vec::with_capacity(m.values.len() + trials);
                    draw(&mut rng, &m.values, m.values.len() + trials, &mut v);
                    MethodTrials::new(m.method.clone(), v)
                })
                .collect();
            // A new lab's name sorts after every real lab's (hex ids, names).
            sim.push((
                format!("~new lab {j:04} (like {lab})"),
                campaign.clone(),
                ms,
            ));
        }
        match decide(input, &locals_of(input, &sim, cache)) {
            Ok(Some(d)) if d.separated => {
                separated += 1;
                if d.ahead.as_ref() == Some(&input.a) {
                    a_ahead += 1;
                }
            }
            Ok(_) => {}
            Err(_) => failed += 1,
        }
    }
    point(
        trials,
        labs,
        opts.simulations,
        separated,
        a_ahead,
        failed,
        opts.power,
    )
}
