//! `rb2 plan LOG --task TASK --a METHOD --b METHOD`: how many more test trials per lab and
//! how many more labs the board of an export would need to separate two methods
//! (`rb2_store::plan`, `rb2_ranker::power`), the export verified as `rb2 reproduce` verifies
//! it first.

use std::path::PathBuf;

use clap::Args;
use rb2_protocol::task::Task;
use rb2_ranker::power::PowerOptions;
use rb2_store::plan::{Plan, PlanRequest, plan};

/// Power analysis: how many more test trials per lab, and how many more labs, the board
/// needs to separate method A from method B at alpha with the target power.
///
/// "Separated" is the board's own decision: each lab's local ranking (Tukey HSD over every
/// method it ran, at the federation's alpha and ranking version), then the task's
/// Plackett-Luce fit over the methods the board ranks, and the Holm-adjusted Wald test of A
/// against B among all pairs of the task's methods — the test that puts one of them below
/// the other on the board. Power = the share of simulated boards on which that test is
/// below alpha (either way round; `a ahead` says how often A was the one ahead), with its
/// Monte-Carlo standard error.
///
/// Simulation: seeded resampling of the board's own trials, not fitted per-method rates.
/// An added trial of a method at a lab is drawn, with replacement, from that lab's observed
/// test metrics of the method; an added lab is a copy of a lab that ran both A and B (drawn
/// uniformly), its trials drawn from that lab's, as many per method as it ran plus the
/// added trials. Resampling keeps each lab's own offsets (labs differ in raw scores; only
/// their rankings are pooled) and works alike for success/failure and fractional metrics.
/// It takes the observed results as the truth (a plug-in analysis): a method that never
/// succeeded at a lab never does in the simulation, a difference seen by chance is taken as
/// real, and new labs are only as varied as the labs on the board. The current trials are
/// kept; each simulated board is the current one plus the additions. The same seed gives the
/// same output, byte for byte.
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// An export file (`rb2 export`, `rb2 sync`).
    pub file: PathBuf,
    /// The task whose board decides (pouring, scooping, zipping, insertion).
    #[arg(long)]
    pub task: Task,
    /// Method A, by its label on the board (e.g. "BC-Open").
    #[arg(long)]
    pub a: String,
    /// Method B, by its label on the board.
    #[arg(long)]
    pub b: String,
    /// Level of the local HSDs and the global Holm-Wald tests [default: the federation's
    /// alpha, from its genesis; 0.05 unless it says otherwise].
    #[arg(long)]
    pub alpha: Option<f64>,
    /// Target power.
    #[arg(long, default_value_t = 0.8)]
    pub power: f64,
    /// Seed of the simulation.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Simulated boards per grid point (the Monte-Carlo SE of a power p is sqrt(p(1-p)/N)).
    #[arg(long, default_value_t = 100)]
    pub simulations: usize,
    /// Grid of added test trials per method in each lab's campaign (new labs' included).
    #[arg(long, value_delimiter = ',', default_value = "0,10,30,100")]
    pub trials: Vec<usize>,
    /// Grid of added labs.
    #[arg(long, value_delimiter = ',', default_value = "0,1,2,4,8,16")]
    pub labs: Vec<usize>,
}

pub fn run(args: PlanArgs, json: bool) -> anyhow::Result<()> {
    let r = super::export::reproduce_with_board(&args.file)?;
    let (ex, ledger, board, full) = (&r.export, &r.ledger, &r.derived, &*r.board);
    let req = PlanRequest {
        task: args.task,
        a: args.a,
        b: args.b,
        alpha: args.alpha,
        options: PowerOptions {
            power: args.power,
            simulations: args.simulations,
            added_trials: args.trials,
            added_labs: args.labs,
            seed: args.seed,
        },
    };
    let p = plan(ledger, &ex.records, full, &req)?;
    if json {
        return crate::cmd::print_json(&serde_json::json!({
            "digest": board.digest,
            "plan": p,
        }));
    }
    print_plan(&board.digest, &p)
}

fn print_plan(digest: &str, p: &Plan) -> anyhow::Result<()> {
    let q = &p.plan;
    outln!("board digest {digest}");
    outln!(
        "{}: {} vs {} at alpha {}, target power {}; {} simulated boards per point, seed {}",
        q.task,
        q.a,
        q.b,
        q.alpha,
        q.target_power,
        q.simulations,
        q.seed
    );
    let c = &q.current;
    outln!(
        "now: {} ({} ahead, log-worth difference {:.3}, Holm-adjusted p {:.3})",
        if c.separated {
            "separated"
        } else {
            "not separated"
        },
        c.ahead.as_deref().unwrap_or("neither"),
        c.log_worth_diff,
        c.p_adjusted
    );
    for g in &p.trials_now {
        outln!(
            "  {} / {}: {} test trials of {}, {} of {}",
            g.lab,
            g.campaign,
            g.a,
            q.a,
            g.b,
            q.b
        );
    }
    let templates: Vec<String> = q
        .templates
        .iter()
        .map(|(lab, campaign)| format!("{lab} / {campaign}"))
        .collect();
    outln!("new labs are drawn like: {}", templates.join(", "));
    outln!("");
    outln!("  +labs  +trials  power  ± MC SE  a ahead  reaches");
    outln!("  -----  -------  -----  -------  -------  -------");
    for x in &q.points {
        outln!(
            "  {:>5}  {:>7}  {:>5.2}  {:>7.3}  {:>7}  {}",
            x.added_labs,
            x.added_trials,
            x.power,
            x.mc_se,
            x.a_ahead,
            if x.reaches_target { "yes" } else { "" }
        );
    }
    outln!("");
    let show = |x: Option<usize>, unit: &str| {
        x.map_or("not reached within the grid".to_string(), |v| {
            format!("+{v} {unit}")
        })
    };
    outln!(
        "more trials only (no new lab): {}",
        show(q.trials_only, "test trials per method and lab")
    );
    outln!(
        "more labs only (no more trials): {}",
        show(q.labs_only, "labs")
    );
    for f in &q.frontier {
        outln!(
            "  with +{} labs: {}",
            f.added_labs,
            show(f.added_trials, "test trials per method and lab")
        );
    }
    Ok(())
}
