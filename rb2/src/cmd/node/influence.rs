//! `rb2 influence LOG`: which labs and campaigns the board of an export hangs on
//! (leave-one-lab-out and leave-one-campaign-out refits, `rb2_store::influence`), verified
//! as `rb2 reproduce` verifies the export first.

use std::path::PathBuf;

use clap::Args;
use rb2_store::influence::{Influence, LeftOut, influence};

#[derive(Debug, Args)]
pub struct InfluenceArgs {
    /// An export file (`rb2 export`, `rb2 sync`).
    pub file: PathBuf,
}

pub fn run(args: InfluenceArgs, json: bool) -> anyhow::Result<()> {
    let r = super::export::reproduce_with_board(&args.file)?;
    let (ex, ledger, board, full) = (&r.export, &r.ledger, &r.derived, &*r.board);
    let report = influence(ledger, &ex.records, full);
    if json {
        return crate::cmd::print_json(&serde_json::json!({
            "digest": board.digest,
            "refits": report,
        }));
    }
    outln!("board digest {}; {} refits", board.digest, report.len());
    for r in &report {
        outln!("{}", line(r));
    }
    Ok(())
}

fn line(r: &Influence) -> String {
    let what = match &r.left_out {
        LeftOut::Lab { name, .. } => format!("without lab {name}"),
        LeftOut::Campaign { name, campaign, .. } => {
            format!("without campaign {campaign:?} of {name}")
        }
    };
    if r.changes.is_empty() {
        return format!("  {what}: no ranking changes");
    }
    let scopes: Vec<String> = r
        .changes
        .iter()
        .map(|c| {
            let ranks: Vec<String> = c
                .rank_changes
                .iter()
                .map(|m| {
                    let show = |x: Option<u32>| x.map_or("–".to_string(), |v| v.to_string());
                    format!("{} {} → {}", m.method, show(m.before), show(m.after))
                })
                .collect();
            let top = if c.top_changed() {
                format!(
                    " TOP CHANGES ({} → {})",
                    c.top_before.join(", "),
                    c.top_after.join(", ")
                )
            } else {
                String::new()
            };
            format!("{}{top}: {}", c.scope, ranks.join("; "))
        })
        .collect();
    format!("  {what}: {}", scopes.join(" | "))
}
