//! `rb2 export`, `rb2 import`, `rb2 reproduce`: the signed log as a file, and the board
//! re-derived from it with no network.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::Args;

use rb2_protocol::export::Export;
use rb2_store::db::Store;
use rb2_store::export::reproduce;
use rb2_store::lab::LabDir;
use rb2_store::ledger::Ledger;

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct ExportArgs {
    /// `trials`: the trials as a table instead of the signed log.
    #[command(subcommand)]
    pub what: Option<ExportWhat>,
    /// The lab directory whose signed log to export.
    #[arg(long, required = true)]
    pub dir: Option<PathBuf>,
    /// The export file to write.
    #[arg(long, required = true)]
    pub out: Option<PathBuf>,
    /// Set from the global `--json`.
    #[arg(skip)]
    pub json: bool,
}

#[derive(Debug, clap::Subcommand)]
pub enum ExportWhat {
    /// One row per trial (lab, org, task, campaign, method and its hashes, split, object,
    /// position, metric, success, record id) for pandas or R, from a lab's log or an export.
    Trials(TrialsArgs),
}

#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["dir", "from"])))]
pub struct TrialsArgs {
    /// Table format: csv, or parquet (typed columns: int64, double, boolean, UTF-8).
    #[arg(long, default_value = "csv", value_parser = ["csv", "parquet"])]
    pub format: String,
    /// A lab directory (its running node is asked, else its store is read).
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// An export file (`rb2 export`).
    #[arg(long)]
    pub from: Option<PathBuf>,
    /// Where to write the table (default: standard output).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `rb2 export trials`: the log's trials as CSV or Parquet (the same columns). The rows come from records that verify:
/// an export file is checked whole (its board reproduced, its digest matched) first.
fn trials(args: TrialsArgs, json: bool) -> anyhow::Result<()> {
    let bytes = match (&args.dir, &args.from) {
        (Some(dir), _) => log_of(&LabDir(dir.clone()))?,
        (None, Some(file)) => {
            std::fs::read(file).with_context(|| format!("reading {}", file.display()))?
        }
        (None, None) => bail!("rb2 export trials needs --dir or --from"),
    };
    let export = Export::from_bytes(&bytes)?;
    let (_, board) = reproduce(&export)?;
    if board.digest != export.digest {
        bail!(
            "the log does not reproduce its own board (digest {} instead of {}): not exported",
            board.digest,
            export.digest
        );
    }
    let rows = rb2_store::trials::trial_rows(&export);
    let table = if args.format == "parquet" {
        rb2_store::trials_parquet::to_parquet(&rows)?
    } else {
        let mut w = csv::Writer::from_writer(Vec::new());
        for r in &rows {
            w.serialize(r)?;
        }
        w.into_inner().map_err(|e| anyhow::anyhow!("{e}"))?
    };
    match &args.out {
        Some(out) => {
            rb2_store::fsutil::write_atomic(out, &table)?;
            if json {
                crate::cmd::print_json(&serde_json::json!({"out": out, "rows": rows.len()}))?;
            } else {
                outln!("{} trials to {}", rows.len(), out.display());
            }
        }
        None => {
            use std::io::Write;
            std::io::stdout().write_all(&table)?;
        }
    }
    Ok(())
}

#[derive(Debug, Args)]
pub struct ImportArgs {
    /// The lab directory of the node to seed (its node must not be running).
    #[arg(long)]
    pub dir: PathBuf,
    /// An export file.
    pub file: PathBuf,
}

#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// An export file.
    pub file: PathBuf,
    /// Set from the global `--json`.
    #[arg(skip)]
    pub json: bool,
}

fn open_store(dir: &LabDir) -> anyhow::Result<(Store, Ledger)> {
    let store = Store::open(&dir.store())
        .with_context(|| format!("opening {} (is the node running?)", dir.store().display()))?;
    let genesis = store
        .genesis()?
        .context("the store has no genesis yet: start the node once or import")?;
    let ledger = Ledger::load(&store, &genesis)?;
    Ok((store, ledger))
}

/// A lab's signed log as export bytes: from its running node, else from its store.
fn log_of(dir: &LabDir) -> anyhow::Result<Vec<u8>> {
    // A running node owns the store: ask it; otherwise read the store directly.
    Ok(match crate::client::NodeApi::find(dir)? {
        Some(node) => node.get("/api/export")?,
        None => {
            let (store, ledger) = open_store(dir)?;
            rb2_store::export::snapshot(&store, &ledger)?.to_bytes()
        }
    })
}

pub fn export(mut args: ExportArgs, json: bool) -> anyhow::Result<()> {
    args.json |= json;
    if let Some(ExportWhat::Trials(t)) = args.what {
        return trials(t, args.json);
    }
    let (Some(dir), Some(out)) = (args.dir, args.out) else {
        bail!("rb2 export needs --dir and --out");
    };
    let bytes = log_of(&LabDir(dir))?;
    let ex = Export::from_bytes(&bytes)?;
    rb2_store::fsutil::write_atomic(&out, &bytes)?;
    let summary = serde_json::json!({"out": out, "records": ex.records.len(), "proofs": ex.proofs.len(), "digest": ex.digest});
    if args.json {
        crate::cmd::print_json(&summary)?;
    } else {
        outln!(
            "exported {} records ({} proofs) to {}",
            ex.records.len(),
            ex.proofs.len(),
            out.display()
        );
        outln!("board digest {}", ex.digest);
    }
    Ok(())
}

pub fn reproduce_cmd(mut args: ReproduceArgs, json: bool) -> anyhow::Result<()> {
    args.json |= json;
    let bytes =
        std::fs::read(&args.file).with_context(|| format!("reading {}", args.file.display()))?;
    let ex = Export::from_bytes(&bytes)
        .with_context(|| format!("{} is not a valid export", args.file.display()))?;
    let (_, board) = reproduce(&ex)?;
    let matches = board.digest == ex.digest;
    if args.json {
        let v = serde_json::json!({
            "digest": board.digest,
            "export_digest": ex.digest,
            "matches": matches,
            "records": ex.records.len(),
            "board": board.board.as_deref(),
        });
        crate::cmd::print_json(&v)?;
    } else {
        if let Some(b) = &board.board {
            out!("{}", rb2_node::web::render_text(b));
        }
        outln!(
            "verified {} records; board digest {}",
            ex.records.len(),
            board.digest
        );
        outln!(
            "{}",
            if matches {
                "matches the digest recorded at export"
            } else {
                "DIFFERS from the digest recorded at export"
            }
        );
    }
    if !matches {
        bail!(
            "reproduced digest {} differs from the export's {}",
            board.digest,
            ex.digest
        );
    }
    Ok(())
}

pub fn import(args: ImportArgs, _json: bool) -> anyhow::Result<()> {
    let bytes =
        std::fs::read(&args.file).with_context(|| format!("reading {}", args.file.display()))?;
    let ex = Export::from_bytes(&bytes)?;
    // Verify the whole log before touching the store: every record strictly, and the board
    // it derives against the digest it claims. A damaged export imports nothing.
    let (_, board) = reproduce(&ex).with_context(|| {
        format!(
            "{} does not verify; nothing was imported",
            args.file.display()
        )
    })?;
    if board.digest != ex.digest {
        bail!(
            "{}: its records derive the board {}, not the {} it claims; nothing was imported",
            args.file.display(),
            board.digest,
            ex.digest
        );
    }
    let dir = LabDir(args.dir);
    let store = Store::open(&dir.store())
        .with_context(|| format!("opening {} (is the node running?)", dir.store().display()))?;
    store.init_genesis(&ex.genesis)?;
    let mut ledger = Ledger::load(&store, &ex.genesis)?;
    let mut appended = 0;
    let mut rejected = 0;
    let chunks = ex
        .records
        .chunks(1024)
        .map(|chunk| chunk.iter().map(|r| r.bytes().to_vec()).collect());
    ledger.ingest_chunks(&store, chunks, |r| {
        appended += r.appended.len();
        rejected += r.rejected.len();
    })?;
    for p in &ex.proofs {
        ledger.ingest(&store, vec![p.first.clone(), p.second.clone()])?;
    }
    if rejected > 0 {
        bail!(
            "imported {appended} records into {}, but this store refused {rejected} that the \
             export's own verification accepted (a store of another federation?)",
            dir.store().display()
        );
    }
    outln!(
        "imported {appended} records into {} ({rejected} rejected)",
        dir.store().display()
    );
    Ok(())
}

/// An export file verified as `rb2 reproduce` verifies it (every record replayed strictly,
/// the board derived), with a board: what `rb2 influence`, `rb2 plan` and `rb2 plot` read.
pub struct Reproduced {
    pub export: Export,
    pub ledger: Ledger,
    pub derived: rb2_store::board::DerivedBoard,
    pub board: std::sync::Arc<rb2_ranker::board::Board>,
}

/// Reads, verifies and derives `path`; an export whose board does not derive is an error.
pub fn reproduce_with_board(path: &Path) -> anyhow::Result<Reproduced> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let export = Export::from_bytes(&bytes)
        .with_context(|| format!("{} is not a valid export", path.display()))?;
    let (ledger, derived) = reproduce(&export)?;
    let Some(board) = derived.board.clone() else {
        bail!(
            "the export's board does not derive: {}",
            derived.error.unwrap_or_default()
        );
    };
    Ok(Reproduced {
        export,
        ledger,
        derived,
        board,
    })
}
