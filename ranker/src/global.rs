//! Global rankings (DESIGN §7): per task and over all tasks, from the labs' local rankings.
//!
//! Each local ranking becomes one Plackett-Luce ranking (methods with equal local rank form a
//! tie group, best group first). The PL fit gives log-worths with a data-only covariance; a
//! method's global rank is 1 + the number of methods significantly better than it (pairwise
//! Wald tests on log-worth differences with the full covariance, Holm-adjusted at alpha), the
//! same rule as the local ranking, so ties are reported as in the RB2 paper's table. Rank
//! uncertainty comes from a lab-cluster bootstrap: labs are resampled with replacement (a lab
//! drawn twice counts twice) with the caller's seeded RNG, and each method's rank is
//! recomputed by the same rule; the interval is the percentile interval at the same alpha.
//!
//! Pseudo-rankings: RB2 networks are never strongly connected (a method that never wins has an
//! infinite MLE), so by default (`Npseudo::Auto`) a fit uses plain maximum likelihood when the
//! win/loss network is strongly connected and `npseudo = 0.5` otherwise (R PlackettLuce's
//! usual choice and the one of the `pl_rb2_*` reference fits): half a win and half a loss
//! against a hypothetical average method, a weak shrinkage that keeps every log-worth finite.

use crate::local::LocalRanking;
use crate::plackett_luce::{PlError, PlFit, PlOptions, Rankings};
use crate::version::RankingVersion;
use rand::Rng;
pub use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use thiserror::Error;

/// The pseudo-ranking weight used when the network needs it.
pub const DEFAULT_NPSEUDO: f64 = 0.5;

/// How many pseudo-rankings to add.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Npseudo {
    /// 0 when the win/loss network is strongly connected, `DEFAULT_NPSEUDO` otherwise.
    Auto,
    Fixed(f64),
}

/// Settings of the global ranking.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlobalOptions {
    /// Family-wise level of the Holm-adjusted Wald tests and of the bootstrap interval.
    pub alpha: f64,
    pub npseudo: Npseudo,
    /// Number of lab-cluster bootstrap replicates (0 = none).
    pub bootstrap: usize,
}

impl Default for GlobalOptions {
    fn default() -> Self {
        GlobalOptions {
            alpha: 0.05,
            npseudo: Npseudo::Auto,
            bootstrap: 200,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Error)]
pub enum GlobalError {
    #[error("no local rankings given")]
    NoLocalRankings,
    #[error("alpha must be in (0, 1), got {0}")]
    BadAlpha(f64),
    #[error("{scope}: {source}")]
    Fit { scope: String, source: PlError },
}

/// One method's line of a global ranking.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GlobalEntry {
    pub method: String,
    /// 1 + the number of methods significantly better.
    pub rank: u32,
    pub n_significantly_better: u32,
    /// Centred log-worth (mean over methods 0).
    pub log_worth: f64,
    pub log_worth_se: Option<f64>,
    pub quasi_se: Option<f64>,
    /// Share of worth (sums to 1 over the methods).
    pub worth: f64,
    /// Number of local rankings this method appears in.
    pub n_local_rankings: usize,
    /// Bootstrap percentile interval of the rank (None without bootstrap replicates).
    pub rank_lower: Option<u32>,
    pub rank_upper: Option<u32>,
    /// Position by worth: 1 + the number of methods with a larger estimated worth. Unlike
    /// `rank` it says nothing about significance; its bootstrap interval below says how
    /// firmly the data place the method (a wide one where `rank` reads "1 [1, 1]" is a
    /// method the data cannot separate from its neighbours yet).
    pub position: u32,
    /// Bootstrap percentile interval of the position (None without bootstrap replicates).
    pub position_lower: Option<u32>,
    pub position_upper: Option<u32>,
    /// Replicates in which the method was present and the fit succeeded.
    pub bootstrap_n: usize,
}

/// A global ranking over one scope (a task, or all tasks).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GlobalRanking {
    /// Task name, or "all" for the ranking over all tasks.
    pub scope: String,
    pub n_local_rankings: usize,
    pub labs: Vec<String>,
    pub npseudo: f64,
    pub tie_orders: Vec<usize>,
    pub loglik: f64,
    /// False when the data-only information is singular: no SEs, every method ranked 1.
    pub standard_errors: bool,
    /// Sorted by rank, then by decreasing worth, then by name.
    pub entries: Vec<GlobalEntry>,
    pub bootstrap_replicates: usize,
    pub bootstrap_failed: usize,
}

/// Global rankings per task (sorted by task name) and over all tasks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GlobalReport {
    pub alpha: f64,
    pub tasks: Vec<GlobalRanking>,
    pub overall: GlobalRanking,
}

/// The PL ranking of one local ranking: methods grouped by equal local rank, best first.
pub fn local_to_groups(local: &LocalRanking) -> Vec<Vec<String>> {
    let mut entries: Vec<(u32, &str)> = local
        .entries
        .iter()
        .map(|e| (e.rank, e.method.as_str()))
        .collect();
    entries.sort();
    let mut groups: Vec<Vec<String>> = Vec::new();
    let mut last = None;
    for (rank, m) in entries {
        if last == Some(rank) {
            if let Some(g) = groups.last_mut() {
                g.push(m.to_string());
            }
        } else {
            groups.push(vec![m.to_string()]);
            last = Some(rank);
        }
    }
    groups
}

/// Global ranks from a PL fit: 1 + #methods significantly better (Holm-adjusted pairwise Wald
/// tests at `alpha`), in the fit's item order. Without a covariance every method is ranked 1.
pub fn significance_ranks(fit: &PlFit, alpha: f64) -> Vec<u32> {
    let n = fit.items.len();
    let theta: Vec<f64> = fit.log_worth_ref_first.values().collect();
    let mut better = vec![0u32; n];
    let Some(tests) = holm_tests(fit) else {
        return vec![1; n];
    };
    for t in tests {
        if t.adjusted < alpha {
            if theta[t.a] > theta[t.b] {
                better[t.b] += 1;
            } else if theta[t.b] > theta[t.a] {
                better[t.a] += 1;
            }
        }
    }
    better.iter().map(|&k| k + 1).collect()
}

/// One pairwise Wald test of a fit's log-worths, with its Holm-adjusted p-value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HolmTest {
    /// Item indices of the fit, `a < b`.
    pub a: usize,
    pub b: usize,
    /// Two-sided Wald p-value of θ_a = θ_b (1 when the variance is not positive).
    pub p: f64,
    /// Holm step-down adjusted p-value: the pair is significant at `alpha` when it is below.
    pub adjusted: f64,
}

/// Every pairwise test of `fit` in Holm order (ascending p), with the adjusted p-values the
/// global ranks are decided by; None without a covariance or with fewer than two items.
pub fn holm_tests(fit: &PlFit) -> Option<Vec<HolmTest>> {
    let n = fit.items.len();
    let theta: Vec<f64> = fit.log_worth_ref_first.values().collect();
    if fit.vcov_ref_first.is_none() || n < 2 {
        return None;
    }
    let mut tests: Vec<(f64, usize, usize)> = Vec::with_capacity(n * (n - 1) / 2);
    for a in 0..n {
        for b in a + 1..n {
            let var = fit.diff_variance(a, b).unwrap_or(f64::NAN);
            let p = if var > 0.0 && var.is_finite() {
                let z = (theta[a] - theta[b]).abs() / var.sqrt();
                libm::erfc(z / std::f64::consts::SQRT_2)
            } else {
                1.0
            };
            tests.push((p, a, b));
        }
    }
    let m = tests.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&x, &y| tests[x].0.total_cmp(&tests[y].0).then(x.cmp(&y)));
    let mut running = 0.0f64;
    let mut out = Vec::with_capacity(m);
    for (j, &t) in order.iter().enumerate() {
        let (p, a, b) = tests[t];
        running = running.max(((m - j) as f64 * p).min(1.0));
        out.push(HolmTest {
            a,
            b,
            p,
            adjusted: running,
        });
    }
    Some(out)
}

/// How the global ranking of one scope decides between two methods.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairDecision {
    /// The Holm-adjusted Wald test of the two log-worths is below alpha.
    pub separated: bool,
    /// The method with the larger log-worth (None when equal).
    pub ahead: Option<String>,
    /// log-worth(a) − log-worth(b).
    pub log_worth_diff: f64,
    pub p: f64,
    pub p_adjusted: f64,
}

/// The Holm-Wald decision between methods `a` and `b` in the global ranking of `locals` taken
/// as one scope: the same canonical order, Plackett-Luce fit (`npseudo`, ranking `version`)
/// and Holm family over every pair of the scope's methods as `global_rankings_with`, so a
/// pair is separated exactly when the board would rank one of them above the other because
/// of it. None when either method is not in the fit.
pub fn pair_decision(
    locals: &[LocalRanking],
    a: &str,
    b: &str,
    alpha: f64,
    npseudo: Npseudo,
    version: RankingVersion,
) -> Result<Option<PairDecision>, GlobalError> {
    if locals.is_empty() {
        return Err(GlobalError::NoLocalRankings);
    }
    if !(alpha > 0.0 && alpha < 1.0) {
        return Err(GlobalError::BadAlpha(alpha));
    }
    let sorted = canonical_order(locals);
    let labs = lab_names(&sorted);
    let scope = make_scope("pair".to_string(), sorted.iter().collect(), &labs);
    let fit_err = |source| GlobalError::Fit {
        scope: scope.name.clone(),
        source,
    };
    let (set, _) = scope_rankings(&scope, &vec![1.0; labs.len()]).map_err(fit_err)?;
    let f = fit_scope(&set, npseudo, false, version, 0).map_err(fit_err)?;
    let index = |m: &str| f.items.iter().position(|x| x == m);
    let (Some(ia), Some(ib)) = (index(a), index(b)) else {
        return Ok(None);
    };
    let theta: Vec<f64> = f.log_worth_ref_first.values().collect();
    let diff = theta[ia] - theta[ib];
    let ahead = match diff.partial_cmp(&0.0) {
        Some(std::cmp::Ordering::Greater) => Some(a.to_string()),
        Some(std::cmp::Ordering::Less) => Some(b.to_string()),
        _ => None,
    };
    let (lo, hi) = (ia.min(ib), ia.max(ib));
    let test = holm_tests(&f).and_then(|ts| ts.into_iter().find(|t| t.a == lo && t.b == hi));
    let (p, p_adjusted) = test.map_or((1.0, 1.0), |t| (t.p, t.adjusted));
    Ok(Some(PairDecision {
        separated: p_adjusted < alpha && ahead.is_some(),
        ahead,
        log_worth_diff: diff,
        p,
        p_adjusted,
    }))
}

/// A local ranking with its PL groups (`local_to_groups`), worked out once.
type Grouped<'a> = (&'a LocalRanking, Vec<Vec<String>>);

/// `locals` in canonical order (task, lab, campaign, then PL groups), so the caller's
/// listing order does not matter.
fn canonical_order(locals: &[LocalRanking]) -> Vec<Grouped<'_>> {
    let mut keyed: Vec<Grouped<'_>> = locals.iter().map(|l| (l, local_to_groups(l))).collect();
    keyed.sort_by(|(a, ga), (b, gb)| {
        (a.task.as_str(), a.lab.as_str(), a.campaign.as_str())
            .cmp(&(b.task.as_str(), b.lab.as_str(), b.campaign.as_str()))
            .then_with(|| ga.cmp(gb))
    });
    keyed
}

/// The labs of `locals`, each once, in name order.
fn lab_names(locals: &[Grouped<'_>]) -> Vec<String> {
    let labs: BTreeSet<&str> = locals.iter().map(|(l, _)| l.lab.as_str()).collect();
    labs.into_iter().map(str::to_string).collect()
}

/// A scope over `ls`, whose labs are indices into `all_labs` (every lab of the ranking, in
/// name order).
fn make_scope<'a>(name: String, ls: Vec<&Grouped<'a>>, all_labs: &[String]) -> Scope<'a> {
    let methods: Vec<String> = ls
        .iter()
        .flat_map(|(l, _)| l.entries.iter().map(|e| e.method.clone()))
        .collect::<BTreeSet<String>>()
        .into_iter()
        .collect();
    let labs: BTreeSet<String> = ls.iter().map(|(l, _)| l.lab.clone()).collect();
    let method_index: BTreeMap<&str, usize> = methods
        .iter()
        .enumerate()
        .map(|(i, m)| (m.as_str(), i))
        .collect();
    let lab_index: BTreeMap<&str, usize> = all_labs
        .iter()
        .enumerate()
        .map(|(i, l)| (l.as_str(), i))
        .collect();
    let groups = ls
        .iter()
        .map(|(_, groups)| {
            groups
                .iter()
                .map(|g| g.iter().map(|m| method_index[m.as_str()]).collect())
                .collect()
        })
        .collect();
    let lab_of = ls.iter().map(|(l, _)| lab_index[l.lab.as_str()]).collect();
    Scope {
        name,
        locals: ls.iter().map(|(l, _)| *l).collect(),
        groups,
        lab_of,
        methods,
        labs: labs.into_iter().collect(),
    }
}

struct Scope<'a> {
    name: String,
    locals: Vec<&'a LocalRanking>,
    /// Each local ranking's PL groups (`local_to_groups`) as indices into `methods`, worked
    /// out once for the fit and every bootstrap replicate.
    groups: Vec<Vec<Vec<usize>>>,
    /// Each local ranking's lab, as an index into the ranking's labs.
    lab_of: Vec<usize>,
    methods: Vec<String>,
    labs: Vec<String>,
}

/// The PL rankings of a scope with each lab's local rankings weighted by `lab_weight` (by
/// lab index: the bootstrap multiplicity), over the methods that occur with positive weight;
/// also returns the scope-method index of each PL item.
fn scope_rankings(scope: &Scope, lab_weight: &[f64]) -> Result<(Rankings, Vec<usize>), PlError> {
    let weight = |i: usize| lab_weight.get(scope.lab_of[i]).copied().unwrap_or(0.0);
    let mut present = vec![false; scope.methods.len()];
    for (i, groups) in scope.groups.iter().enumerate() {
        if weight(i) > 0.0 {
            for m in groups.iter().flatten() {
                present[*m] = true;
            }
        }
    }
    let members: Vec<usize> = (0..scope.methods.len()).filter(|&i| present[i]).collect();
    let mut item_of = vec![usize::MAX; scope.methods.len()];
    for (k, &m) in members.iter().enumerate() {
        item_of[m] = k;
    }
    let names: Vec<String> = members.iter().map(|&i| scope.methods[i].clone()).collect();
    let mut set = Rankings::new(names)?;
    let mut mapped: Vec<Vec<usize>> = Vec::new();
    for (i, groups) in scope.groups.iter().enumerate() {
        let w = weight(i);
        if w == 0.0 {
            continue;
        }
        mapped.clear();
        mapped.extend(
            groups
                .iter()
                .map(|g| g.iter().map(|m| item_of[*m]).collect::<Vec<usize>>()),
        );
        set.push(&mapped, w)?;
    }
    Ok((set, members))
}

fn fit_scope(
    set: &Rankings,
    npseudo: Npseudo,
    quasi: bool,
    version: RankingVersion,
    threads: usize,
) -> Result<PlFit, PlError> {
    let fit = |set: &Rankings, opts: &PlOptions| version.fit_plackett_luce(set, opts);
    let mut base = PlOptions {
        quasi,
        ..PlOptions::default()
    };
    base.solver.threads = threads;
    match npseudo {
        Npseudo::Fixed(x) => fit(set, &PlOptions { npseudo: x, ..base }),
        Npseudo::Auto => match fit(
            set,
            &PlOptions {
                npseudo: 0.0,
                ..base
            },
        ) {
            Err(PlError::NotStronglyConnected { .. }) => fit(
                set,
                &PlOptions {
                    npseudo: DEFAULT_NPSEUDO,
                    ..base
                },
            ),
            other => other,
        },
    }
}

/// One bootstrap replicate of every scope: per scope, the ranks and positions of the
/// methods present (by scope-method index), or `None` where its fit failed.
type Replicate = Vec<Option<Vec<(usize, u32, u32)>>>;

fn replicate(
    scopes: &[Scope],
    counts: &[f64],
    opts: &GlobalOptions,
    version: RankingVersion,
) -> Replicate {
    scopes
        .iter()
        .map(|scope| {
            let (set, members) = scope_rankings(scope, counts).ok()?;
            // One thread per fit: the replicates themselves are spread over the cores.
            let f = fit_scope(&set, opts.npseudo, false, version, 1).ok()?;
            // Ranks and positions among the methods present in this replicate.
            let ranks = significance_ranks(&f, opts.alpha);
            let positions = worth_positions(&f);
            Some(
                members
                    .iter()
                    .zip(ranks.iter().zip(&positions))
                    .map(|(m, (r, p))| (*m, *r, *p))
                    .collect(),
            )
        })
        .collect()
}

/// Every replicate of `draws` (lab counts), in draw order, fitted on up to the available
/// cores: each is a pure function of its draw, so the thread count changes no result.
fn replicates(
    scopes: &[Scope],
    draws: &[Vec<f64>],
    opts: &GlobalOptions,
    version: RankingVersion,
) -> Vec<Replicate> {
    let threads = if draws.len() < 2 {
        1
    } else {
        std::thread::available_parallelism()
            .map_or(1, |t| t.get())
            .min(draws.len())
    };
    if threads <= 1 {
        return draws
            .iter()
            .map(|d| replicate(scopes, d, opts, version))
            .collect();
    }
    let per = draws.len().div_ceil(threads);
    std::thread::scope(|s| {
        let handles: Vec<_> = draws
            .chunks(per)
            .map(|chunk| {
                s.spawn(move || {
                    chunk
                        .iter()
                        .map(|d| replicate(scopes, d, opts, version))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    })
}

/// Global rankings per task and over all tasks, with a lab-cluster bootstrap drawn from `rng`.
pub fn global_rankings<R: Rng + ?Sized>(
    locals: &[LocalRanking],
    opts: &GlobalOptions,
    rng: &mut R,
) -> Result<GlobalReport, GlobalError> {
    global_rankings_with(locals, opts, rng, RankingVersion::LATEST)
}

/// `global_rankings` with the Plackett-Luce fit of ranking version `version` (a board ranks
/// with its federation's version).
pub fn global_rankings_with<R: Rng + ?Sized>(
    locals: &[LocalRanking],
    opts: &GlobalOptions,
    rng: &mut R,
    version: RankingVersion,
) -> Result<GlobalReport, GlobalError> {
    if locals.is_empty() {
        return Err(GlobalError::NoLocalRankings);
    }
    if !(opts.alpha > 0.0 && opts.alpha < 1.0) {
        return Err(GlobalError::BadAlpha(opts.alpha));
    }
    let sorted = canonical_order(locals);
    let tasks: BTreeSet<&str> = sorted.iter().map(|(l, _)| l.task.as_str()).collect();
    let all_labs = lab_names(&sorted);
    let mut scopes: Vec<Scope> = tasks
        .iter()
        .map(|t| {
            make_scope(
                t.to_string(),
                sorted.iter().filter(|(l, _)| l.task == *t).collect(),
                &all_labs,
            )
        })
        .collect();
    scopes.push(make_scope(
        "all".to_string(),
        sorted.iter().collect(),
        &all_labs,
    ));

    let every_lab = vec![1.0; all_labs.len()];
    let mut results = Vec::with_capacity(scopes.len());
    for scope in &scopes {
        let (set, _) = scope_rankings(scope, &every_lab).map_err(|source| GlobalError::Fit {
            scope: scope.name.clone(),
            source,
        })?;
        let f =
            fit_scope(&set, opts.npseudo, true, version, 0).map_err(|source| GlobalError::Fit {
                scope: scope.name.clone(),
                source,
            })?;
        let ranks = significance_ranks(&f, opts.alpha);
        results.push((
            f,
            ranks,
            vec![Vec::<u32>::new(); scope.methods.len()],
            vec![Vec::<u32>::new(); scope.methods.len()],
            0usize,
        ));
    }

    // Lab-cluster bootstrap over all labs; every scope is refitted on the same draw. The
    // draws come from `rng` first, in replicate order, then the replicates are fitted.
    let draws: Vec<Vec<f64>> = (0..opts.bootstrap)
        .map(|_| {
            let mut count = vec![0.0; all_labs.len()];
            for _ in 0..all_labs.len() {
                count[rng.gen_range(0..all_labs.len())] += 1.0;
            }
            count
        })
        .collect();
    for rep in replicates(&scopes, &draws, opts, version) {
        for (scope_rep, res) in rep.into_iter().zip(results.iter_mut()) {
            let Some(entries) = scope_rep else {
                res.4 += 1;
                continue;
            };
            for (m, rank, position) in entries {
                res.2[m].push(rank);
                res.3[m].push(position);
            }
        }
    }

    let mut rankings: Vec<GlobalRanking> = scopes
        .iter()
        .zip(results)
        .map(|(scope, (f, ranks, boot, boot_pos, failed))| {
            build(scope, &f, &ranks, [boot, boot_pos], failed, opts)
        })
        .collect();
    let overall = rankings.pop().ok_or(GlobalError::NoLocalRankings)?;
    Ok(GlobalReport {
        alpha: opts.alpha,
        tasks: rankings,
        overall,
    })
}

/// Position by worth of each item of a fit: 1 + the number with a strictly larger worth.
pub fn worth_positions(f: &PlFit) -> Vec<u32> {
    let worths: Vec<f64> = f.worth.0.iter().map(|(_, w)| *w).collect();
    worths
        .iter()
        .map(|w| {
            let above = worths.iter().filter(|v| *v > w).count();
            u32::try_from(above).map_or(u32::MAX, |a| a.saturating_add(1))
        })
        .collect()
}

/// `boot`: each method's bootstrap ranks and positions.
fn build(
    scope: &Scope,
    f: &PlFit,
    ranks: &[u32],
    boot: [Vec<Vec<u32>>; 2],
    failed: usize,
    opts: &GlobalOptions,
) -> GlobalRanking {
    let [mut boot, mut boot_pos] = boot;
    let positions = worth_positions(f);
    let n_local: Vec<usize> = scope
        .methods
        .iter()
        .map(|m| {
            scope
                .locals
                .iter()
                .filter(|l| l.entries.iter().any(|e| &e.method == m))
                .count()
        })
        .collect();
    let mut entries: Vec<GlobalEntry> = scope
        .methods
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let samples = &mut boot[i];
            samples.sort_unstable();
            let (lo, hi) = percentile_interval(samples, opts.alpha);
            boot_pos[i].sort_unstable();
            let (plo, phi) = percentile_interval(&boot_pos[i], opts.alpha);
            GlobalEntry {
                method: m.clone(),
                rank: ranks[i],
                n_significantly_better: ranks[i] - 1,
                log_worth: f.log_worth_centred.0[i].1,
                log_worth_se: f.log_worth_centred_se.as_ref().map(|s| s.0[i].1),
                quasi_se: f.quasi.as_ref().map(|q| q.quasi_se.0[i].1),
                worth: f.worth.0[i].1,
                n_local_rankings: n_local[i],
                rank_lower: lo,
                rank_upper: hi,
                position: positions[i],
                position_lower: plo,
                position_upper: phi,
                bootstrap_n: samples.len(),
            }
        })
        .collect();
    entries.sort_by(|a, b| {
        a.rank
            .cmp(&b.rank)
            .then(b.worth.total_cmp(&a.worth))
            .then(a.method.cmp(&b.method))
    });
    GlobalRanking {
        scope: scope.name.clone(),
        n_local_rankings: scope.locals.len(),
        labs: scope.labs.clone(),
        npseudo: f.npseudo,
        tie_orders: f.tie_orders.clone(),
        loglik: f.loglik,
        standard_errors: f.vcov_ref_first.is_some(),
        entries,
        bootstrap_replicates: opts.bootstrap,
        bootstrap_failed: failed,
    }
}

/// Percentile interval of sorted integer samples (inverse empirical CDF at alpha/2, 1 − alpha/2).
fn percentile_interval(sorted: &[u32], alpha: f64) -> (Option<u32>, Option<u32>) {
    let n = sorted.len();
    if n == 0 {
        return (None, None);
    }
    let idx = |p: f64| -> usize {
        let k = (p * n as f64).ceil() as usize;
        k.clamp(1, n) - 1
    };
    (
        Some(sorted[idx(alpha / 2.0)]),
        Some(sorted[idx(1.0 - alpha / 2.0)]),
    )
}
