//! The board as terminal tables, for `rb2 leaderboard` and `rb2 reproduce`.
//!
//! Plain text, fixed-width columns; every string from the records has its control characters
//! replaced, so a hostile method name cannot drive the reader's terminal.

use rb2_ranker::board::{Board, LocalTable, MethodState, RankingTable, ScopeBoard};

use super::format::{interval, num, utc};

/// Replaces control characters (escape sequences, newlines) with '?'.
fn clean(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_control() { '?' } else { c })
        .collect()
}

/// Columns left-aligned, or right-aligned where `right[i]`.
fn table(headers: &[&str], right: &[bool], rows: &[Vec<String>], indent: &str) -> String {
    let cells: Vec<Vec<String>> = rows
        .iter()
        .map(|r| r.iter().map(|c| clean(c)).collect())
        .collect();
    let mut widths: Vec<usize> = headers.iter().map(|h| h.chars().count()).collect();
    for r in &cells {
        for (i, c) in r.iter().enumerate() {
            if i < widths.len() {
                widths[i] = widths[i].max(c.chars().count());
            }
        }
    }
    let line = |r: &[String]| -> String {
        let mut s = String::from(indent);
        for (i, w) in widths.iter().enumerate() {
            let c = r.get(i).map(String::as_str).unwrap_or("");
            let pad = w.saturating_sub(c.chars().count());
            if i > 0 {
                s.push_str("  ");
            }
            if right.get(i).copied().unwrap_or(false) {
                s.push_str(&" ".repeat(pad));
                s.push_str(c);
            } else {
                s.push_str(c);
                if i + 1 < widths.len() {
                    s.push_str(&" ".repeat(pad));
                }
            }
        }
        s.trim_end().to_string() + "\n"
    };
    let head: Vec<String> = headers.iter().map(|h| h.to_string()).collect();
    let mut out = line(&head);
    let rule: Vec<String> = widths.iter().map(|w| "-".repeat(*w)).collect();
    out.push_str(&line(&rule));
    for r in &cells {
        out.push_str(&line(r));
    }
    out
}

fn state(s: MethodState) -> &'static str {
    s.as_str()
}

fn ranking(r: &RankingTable) -> String {
    let rows: Vec<Vec<String>> = r
        .entries
        .iter()
        .map(|e| {
            let rank = if e.rank == e.statistical_rank {
                e.rank.to_string()
            } else {
                format!("{} ({})", e.rank, e.statistical_rank)
            };
            vec![
                rank,
                e.label.clone(),
                state(e.state).to_string(),
                interval(e.rank_lower, e.rank_upper),
                match e.position {
                    Some(p) => format!("{p} {}", interval(e.position_lower, e.position_upper)),
                    None => "–".to_string(),
                },
                num(e.worth, 3),
                format!("{} ± {}", num(e.log_worth, 3), num(e.log_worth_se, 3)),
                num(e.quasi_se, 3),
                e.n_local_rankings.to_string(),
            ]
        })
        .collect();
    let mut out = table(
        &[
            "rank",
            "method",
            "state",
            "rank CI",
            "position",
            "worth",
            "log-worth ± SE",
            "quasi SE",
            "local",
        ],
        &[true, false, false, false, true, true, true, true, true],
        &rows,
        "  ",
    );
    out.push_str(
        "  rank = 1 + methods significantly better; position = 1 + methods with a larger worth,\n  \
         its bootstrap interval how firmly the data place it (wide: more labs or trials needed)\n",
    );
    out.push_str(&format!(
        "  {} local rankings from {} labs; npseudo {}; bootstrap {} replicates ({} failed){}\n",
        r.n_local_rankings,
        r.labs.len(),
        r.npseudo,
        r.bootstrap_replicates,
        r.bootstrap_failed,
        if r.standard_errors {
            ""
        } else {
            "; information singular: no SEs"
        }
    ));
    out
}

fn scope(s: &ScopeBoard) -> String {
    let mut out = String::new();
    match (&s.ranking, &s.error) {
        (Some(r), _) => out.push_str(&ranking(r)),
        (None, Some(e)) => out.push_str(&format!("  no ranking: {}\n", clean(e))),
        (None, None) => {
            out.push_str("  no ranking yet: no local ranking compares two verified methods\n")
        }
    }
    if !s.pending.is_empty() {
        out.push_str("\n  not on the board:\n");
        let rows: Vec<Vec<String>> = s
            .pending
            .iter()
            .map(|p| {
                vec![
                    p.label.clone(),
                    state(p.state).to_string(),
                    p.reason.clone(),
                ]
            })
            .collect();
        out.push_str(&table(&["method", "state", "why"], &[], &rows, "    "));
    }
    if !s.suggested.is_empty() {
        let names: Vec<String> = s
            .suggested
            .iter()
            .map(|x| format!("{} ({})", clean(&x.label), state(x.state)))
            .collect();
        out.push_str(&format!("\n  suggested baselines: {}\n", names.join(", ")));
    }
    out
}

fn local(l: &LocalTable) -> String {
    let rows: Vec<Vec<String>> = l
        .entries
        .iter()
        .map(|e| {
            vec![
                e.rank.to_string(),
                e.label.clone(),
                e.letters.clone(),
                format!("{:.3}", e.mean),
                format!("[{}, {}]", num(e.ci_lower, 3), num(e.ci_upper, 3)),
                e.n.to_string(),
                state(e.state).to_string(),
            ]
        })
        .collect();
    let mut out = format!("  {} / {}\n", clean(&l.lab_name), clean(&l.campaign));
    out.push_str(&table(
        &["rank", "method", "group", "mean", "CI", "n", "state"],
        &[true, false, false, true, false, true, false],
        &rows,
        "    ",
    ));
    out
}

/// The whole board as text.
pub fn render_text(board: &Board) -> String {
    let mut out = format!(
        "RB2 leaderboard: federation {} ({}), algorithm v{}, alpha {}\n",
        clean(&board.federation_name),
        board.federation.short(),
        board.algorithm_version,
        board.alpha
    );
    out.push_str(&format!("board digest {}\n", board.digest()));
    out.push_str(&format!(
        "cut: {} feeds, digest {}\n",
        board.cut.heads.len(),
        &board.cut.digest
    ));
    out.push_str(&format!(
        "{} records, {} counted EvalRuns, {} test trials\n",
        board.counts.records, board.counts.eval_runs, board.counts.test_trials
    ));
    for (why, n) in &board.counts.excluded {
        out.push_str(&format!("  left out: {n} × {}\n", clean(why)));
    }
    for t in &board.tasks {
        let reduced = t
            .reduced_test_set
            .map(|n| format!(", REDUCED test set of {n}"))
            .unwrap_or_default();
        out.push_str(&format!(
            "\n== {} (protocol v{}{reduced}; an independent lab needs {} test trials) ==\n",
            t.task, t.protocol_version, t.min_test_trials
        ));
        out.push_str(&scope(&t.board));
        if !t.local.is_empty() {
            out.push_str("\n local rankings (Tukey HSD; methods sharing a group letter do not differ significantly):\n");
            for l in &t.local {
                out.push_str(&local(l));
            }
        }
        for f in &t.local_failures {
            out.push_str(&format!(
                "  no local ranking for {} / {}: {}\n",
                f.lab.short(),
                clean(&f.campaign),
                clean(&f.error)
            ));
        }
    }
    out.push_str("\n== overall ==\n");
    out.push_str(&scope(&board.overall));

    out.push_str("\n== methods ==\n");
    let rows: Vec<Vec<String>> = board
        .methods
        .iter()
        .map(|m| {
            let verifiers: Vec<String> = m
                .verifiers
                .iter()
                .map(|v| format!("{} ({})", v.lab_name, v.org))
                .collect();
            vec![
                m.label.clone(),
                state(m.state).to_string(),
                if m.proposer.is_some() {
                    format!("{} ({})", m.proposer_name, m.proposer_org)
                } else {
                    m.proposer_name.clone()
                },
                if m.registered_ms == 0 {
                    "–".to_string()
                } else {
                    utc(m.registered_ms)
                },
                if verifiers.is_empty() {
                    "–".to_string()
                } else {
                    verifiers.join(", ")
                },
                m.reasons.join("; "),
            ]
        })
        .collect();
    out.push_str(&table(
        &[
            "method",
            "state",
            "proposer",
            "registered (UTC)",
            "verified by",
            "why",
        ],
        &[],
        &rows,
        "  ",
    ));

    out.push_str("\n== labs ==\n");
    let rows: Vec<Vec<String>> = board
        .labs
        .iter()
        .map(|l| {
            vec![
                if l.name.is_empty() {
                    l.lab.short()
                } else {
                    l.name.clone()
                },
                l.org.clone(),
                if l.certified { "yes" } else { "no" }.to_string(),
                l.equivocated_at
                    .map_or("–".to_string(), |s| format!("at seq {s}")),
                l.eval_runs.to_string(),
                l.lab.short(),
            ]
        })
        .collect();
    out.push_str(&table(
        &["lab", "org", "certified", "equivocated", "runs", "id"],
        &[false, false, false, false, true, false],
        &rows,
        "  ",
    ));
    out
}
