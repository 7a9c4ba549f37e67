//! The leaderboard page: one self-contained HTML document (inline CSS and SVG, no scripts,
//! no external assets), so it renders the same from a lab's node, a saved file or an
//! air-gapped machine. Every record-derived string is escaped.

use std::fmt::Write;

use rb2_ranker::board::{
    Board, LocalTable, MethodState, MethodStatus, RankingRow, RankingTable, ScopeBoard,
};

use super::escape::{esc, interval, num, utc};

const STYLE: &str = r#"
:root { --fg:#1d232b; --muted:#5b6673; --line:#d9dee4; --bg:#f6f7f9; --card:#fff;
  --base:#4161a8; --ver:#1f7a4d; --wait:#a86b00; --pend:#8a3b3b; }
* { box-sizing:border-box; }
body { margin:0; font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif; color:var(--fg); background:var(--bg); }
header { background:#20293a; color:#fff; padding:18px 28px; }
header h1 { margin:0 0 4px; font-size:20px; font-weight:600; }
header .meta { color:#c5cddb; font-size:13px; }
header code { color:#fff; }
main { max-width:1180px; margin:0 auto; padding:18px 28px 48px; }
section.card { background:var(--card); border:1px solid var(--line); border-radius:8px; padding:14px 18px; margin:16px 0; }
h2 { font-size:17px; margin:0 0 8px; }
h3 { font-size:14px; margin:14px 0 6px; color:var(--muted); text-transform:uppercase; letter-spacing:.04em; }
table { border-collapse:collapse; width:100%; margin:4px 0 8px; }
th, td { padding:5px 8px; border-bottom:1px solid var(--line); text-align:left; vertical-align:top; }
th { font-size:12px; color:var(--muted); font-weight:600; background:#fafbfc; }
td.n, th.n { text-align:right; font-variant-numeric:tabular-nums; white-space:nowrap; }
td.m { font-weight:600; }
tr.held td { background:#fff8e8; }
.pill { display:inline-block; padding:1px 8px; border-radius:10px; font-size:12px; color:#fff; white-space:nowrap; }
.baseline { background:var(--base); } .verified { background:var(--ver); }
.awaiting_second_lab { background:var(--wait); } .pending { background:var(--pend); }
.muted { color:var(--muted); } .small { font-size:12px; }
.sugg { display:flex; gap:10px; flex-wrap:wrap; margin:6px 0; }
.sugg div { border:1px solid var(--line); border-radius:6px; padding:6px 10px; background:#fafbfc; }
details { margin:6px 0; } summary { cursor:pointer; color:var(--muted); }
code { font:12px ui-monospace,SFMono-Regular,Menlo,monospace; word-break:break-all; }
.grid { display:grid; grid-template-columns:repeat(auto-fill,minmax(400px,1fr)); gap:12px; }
.local { border:1px solid var(--line); border-radius:6px; padding:8px 10px; }
.err { color:var(--pend); }
"#;

fn pill(s: MethodState) -> String {
    let class = match s {
        MethodState::Baseline => "baseline",
        MethodState::Verified => "verified",
        MethodState::AwaitingSecondLab => "awaiting_second_lab",
        MethodState::Pending => "pending",
    };
    format!("<span class=\"pill {class}\">{}</span>", esc(s.as_str()))
}

/// A rank-interval strip: the track spans ranks 1..=n, the bar the bootstrap interval, the
/// dot the board rank.
fn rank_svg(e: &RankingRow, n: usize) -> String {
    let (w, h, pad) = (140.0, 14.0, 6.0);
    let n = n.max(2) as f64;
    let x = |r: u32| pad + (f64::from(r) - 1.0) / (n - 1.0) * (w - 2.0 * pad);
    let mut s = format!(
        "<svg width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" role=\"img\" aria-label=\"rank interval\">\
         <line x1=\"{pad}\" y1=\"7\" x2=\"{}\" y2=\"7\" stroke=\"#d9dee4\" stroke-width=\"2\"/>",
        w - pad
    );
    if let (Some(lo), Some(hi)) = (e.rank_lower, e.rank_upper) {
        let _ = write!(
            s,
            "<line x1=\"{:.1}\" y1=\"7\" x2=\"{:.1}\" y2=\"7\" stroke=\"#7d93c4\" stroke-width=\"6\" stroke-linecap=\"round\"/>",
            x(lo),
            x(hi)
        );
    }
    let _ = write!(
        s,
        "<circle cx=\"{:.1}\" cy=\"7\" r=\"4\" fill=\"#20293a\"/></svg>",
        x(e.statistical_rank)
    );
    s
}

fn ranking_table(r: &RankingTable) -> String {
    let n = r.entries.len();
    let mut s = String::from(
        "<table><thead><tr><th class=\"n\">Rank</th><th>Method</th><th>State</th>\
         <th>Rank interval (bootstrap)</th><th></th><th class=\"n\">Worth</th>\
         <th class=\"n\">Log-worth ± SE</th><th class=\"n\">Quasi-SE</th>\
         <th class=\"n\">Local rankings</th></tr></thead><tbody>",
    );
    for e in &r.entries {
        let held = e.state == MethodState::AwaitingSecondLab;
        let rank = if e.rank == e.statistical_rank {
            e.rank.to_string()
        } else {
            format!(
                "{} <span class=\"muted small\" title=\"statistical rank\">({})</span>",
                e.rank, e.statistical_rank
            )
        };
        let _ = write!(
            s,
            "<tr{}><td class=\"n\">{rank}</td><td class=\"m\">{}</td><td>{}</td><td>{}</td><td>{}</td>\
             <td class=\"n\">{}</td><td class=\"n\">{} ± {}</td><td class=\"n\">{}</td><td class=\"n\">{}</td></tr>",
            if held { " class=\"held\"" } else { "" },
            esc(&e.label),
            pill(e.state),
            esc(&interval(e.rank_lower, e.rank_upper)),
            rank_svg(e, n),
            num(e.worth, 3),
            num(e.log_worth, 3),
            num(e.log_worth_se, 3),
            num(e.quasi_se, 3),
            e.n_local_rankings
        );
    }
    let _ = write!(
        s,
        "</tbody></table><p class=\"muted small\">{} local rankings from {} labs · npseudo {} · \
         {} bootstrap replicates ({} failed){}. Rank = 1 + the number of methods significantly \
         better (Holm-adjusted Wald tests).</p>",
        r.n_local_rankings,
        r.labs.len(),
        r.npseudo,
        r.bootstrap_replicates,
        r.bootstrap_failed,
        if r.standard_errors {
            ""
        } else {
            " · information singular: no standard errors"
        }
    );
    s
}

fn scope(s: &ScopeBoard) -> String {
    let mut out = String::new();
    match (&s.ranking, &s.error) {
        (Some(r), _) => out.push_str(&ranking_table(r)),
        (None, Some(e)) => {
            let _ = write!(out, "<p class=\"err\">No ranking: {}</p>", esc(e));
        }
        (None, None) => out.push_str(
            "<p class=\"muted\">No ranking yet: no local ranking compares two verified methods.</p>",
        ),
    }
    if !s.suggested.is_empty() {
        out.push_str("<h3>Suggested baselines</h3><div class=\"sugg\">");
        for (i, x) in s.suggested.iter().enumerate() {
            let _ = write!(
                out,
                "<div><b>{}. {}</b> {}</div>",
                i + 1,
                esc(&x.label),
                pill(x.state)
            );
        }
        out.push_str("</div>");
    }
    if !s.pending.is_empty() {
        out.push_str(
            "<h3>Not on the board</h3><table><thead><tr><th>Method</th><th>State</th><th>Why</th></tr></thead><tbody>",
        );
        for p in &s.pending {
            let _ = write!(
                out,
                "<tr><td class=\"m\">{}</td><td>{}</td><td>{}</td></tr>",
                esc(&p.label),
                pill(p.state),
                esc(&p.reason)
            );
        }
        out.push_str("</tbody></table>");
    }
    out
}

fn local(l: &LocalTable) -> String {
    let mut s = format!(
        "<div class=\"local\"><b>{}</b> <span class=\"muted\">· {}</span>\
         <table><thead><tr><th class=\"n\">Rank</th><th>Method</th><th>Group</th>\
         <th class=\"n\">Mean [CI]</th><th class=\"n\">n</th></tr></thead><tbody>",
        esc(&l.lab_name),
        esc(&l.campaign)
    );
    for e in &l.entries {
        let _ = write!(
            s,
            "<tr><td class=\"n\">{}</td><td class=\"m\">{}{}</td><td><code>{}</code></td>\
             <td class=\"n\">{:.3} <span class=\"muted small\">[{}, {}]</span></td><td class=\"n\">{}</td></tr>",
            e.rank,
            esc(&e.label),
            if e.state == MethodState::Pending {
                " <span class=\"muted small\">(pending)</span>"
            } else {
                ""
            },
            esc(&e.letters),
            e.mean,
            num(e.ci_lower, 3),
            num(e.ci_upper, 3),
            e.n
        );
    }
    s.push_str("</tbody></table></div>");
    s
}

fn method_row(m: &MethodStatus) -> String {
    let proposer = if m.proposer.is_some() {
        format!(
            "{} <span class=\"muted\">({})</span>",
            esc(&m.proposer_name),
            esc(&m.proposer_org)
        )
    } else {
        esc(&m.proposer_name)
    };
    let verifiers: Vec<String> = m
        .verifiers
        .iter()
        .map(|v| {
            let tasks: Vec<&str> = v.tasks.iter().map(|t| t.name()).collect();
            format!(
                "{} <span class=\"muted\">({}; {})</span>",
                esc(&v.lab_name),
                esc(&v.org),
                tasks.join(", ")
            )
        })
        .collect();
    let reasons: Vec<String> = m.reasons.iter().map(|r| esc(r)).collect();
    format!(
        "<tr><td class=\"m\">{}<br><code class=\"muted\" title=\"{}\">{}</code></td><td>{}</td><td>{}</td>\
         <td class=\"small\">{}</td><td>{}</td><td class=\"small\">{}</td></tr>",
        esc(&m.label),
        esc(&m.method.to_hex()),
        esc(&m.method.short()),
        pill(m.state),
        proposer,
        if m.registered_ms == 0 {
            "genesis".to_string()
        } else {
            utc(m.registered_ms) + " UTC"
        },
        if verifiers.is_empty() {
            "–".to_string()
        } else {
            verifiers.join("<br>")
        },
        reasons.join("<br>")
    )
}

/// The whole page.
pub fn render_html(board: &Board) -> String {
    let digest = board.digest();
    let mut s = String::with_capacity(64 * 1024);
    let _ = write!(
        s,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>RB2 leaderboard · {}</title><style>{STYLE}</style></head><body>\
         <header><h1>RB2 leaderboard · {}</h1><div class=\"meta\">federation <code>{}</code> · \
         algorithm v{} · α = {} · {} labs · {} counted runs · {} test trials<br>board digest \
         <code>{}</code></div></header><main>",
        esc(&board.federation_name),
        esc(&board.federation_name),
        esc(&board.federation.short()),
        board.algorithm_version,
        board.alpha,
        board.labs.len(),
        board.counts.eval_runs,
        board.counts.test_trials,
        esc(&digest)
    );

    s.push_str("<section class=\"card\"><h2>Overall</h2>");
    s.push_str(&scope(&board.overall));
    s.push_str("</section>");

    for t in &board.tasks {
        let _ = write!(
            s,
            "<section class=\"card\" id=\"{}\"><h2>{}</h2><p class=\"muted small\">protocol v{} · \
             an independent lab verifies a method here with at least {} test trials</p>",
            esc(t.task.name()),
            esc(t.task.name()),
            t.protocol_version,
            t.min_test_trials
        );
        s.push_str(&scope(&t.board));
        if !t.local.is_empty() || !t.local_failures.is_empty() {
            let _ = write!(
                s,
                "<details open><summary>Local rankings per lab ({}) · Tukey-Kramer HSD at α = {}; \
                 methods sharing a group letter do not differ significantly</summary><div class=\"grid\">",
                t.local.len(),
                board.alpha
            );
            for l in &t.local {
                s.push_str(&local(l));
            }
            s.push_str("</div>");
            for f in &t.local_failures {
                let _ = write!(
                    s,
                    "<p class=\"err small\">No local ranking for {} · {}: {}</p>",
                    esc(&f.lab.short()),
                    esc(&f.campaign),
                    esc(&f.error)
                );
            }
            s.push_str("</details>");
        }
        s.push_str("</section>");
    }

    s.push_str(
        "<section class=\"card\"><h2>Methods</h2><table><thead><tr><th>Method</th><th>State</th>\
         <th>Proposer</th><th>Registered</th><th>Verified by</th><th>Why not (yet) on the board</th>\
         </tr></thead><tbody>",
    );
    for m in &board.methods {
        s.push_str(&method_row(m));
    }
    s.push_str("</tbody></table></section>");

    s.push_str(
        "<section class=\"card\"><h2>Labs</h2><table><thead><tr><th>Lab</th><th>Org</th><th>Robot</th>\
         <th>Certified</th><th>Equivocated</th><th class=\"n\">Counted runs</th></tr></thead><tbody>",
    );
    for l in &board.labs {
        let _ = write!(
            s,
            "<tr><td class=\"m\">{}<br><code class=\"muted\">{}</code></td><td>{}</td><td class=\"small\">{}</td>\
             <td>{}</td><td>{}</td><td class=\"n\">{}</td></tr>",
            esc(if l.name.is_empty() {
                "(no certificate)"
            } else {
                &l.name
            }),
            esc(&l.lab.short()),
            esc(&l.org),
            esc(&l.robot),
            if l.certified {
                "yes"
            } else {
                "<b class=\"err\">no</b>"
            },
            l.equivocated_at.map_or("–".to_string(), |q| format!(
                "<b class=\"err\">at seq {q}</b>"
            )),
            l.eval_runs
        );
    }
    s.push_str("</tbody></table></section>");

    let _ = write!(
        s,
        "<section class=\"card\"><h2>Cut and digest</h2><p>This board is a pure function of the \
         signed records up to this cut and algorithm v{}; any peer, or <code>rb2 reproduce</code> \
         on an export, derives the same bytes.</p><p>board digest <code>{}</code><br>cut digest \
         <code>{}</code> · {} records · {} feeds</p>",
        board.algorithm_version,
        esc(&digest),
        esc(&board.cut.digest),
        board.counts.records,
        board.cut.heads.len()
    );
    if !board.counts.excluded.is_empty() {
        s.push_str("<h3>Left out</h3><table><tbody>");
        for (why, n) in &board.counts.excluded {
            let _ = write!(s, "<tr><td>{}</td><td class=\"n\">{n}</td></tr>", esc(why));
        }
        s.push_str("</tbody></table>");
    }
    s.push_str(
        "<details><summary>Feed heads</summary><table><thead><tr><th>Lab</th><th class=\"n\">Seq</th>\
         <th>Head record</th></tr></thead><tbody>",
    );
    for h in &board.cut.heads {
        let _ = write!(
            s,
            "<tr><td><code>{}</code></td><td class=\"n\">{}</td><td><code>{}</code></td></tr>",
            esc(&h.lab.to_hex()),
            h.seq,
            esc(&h.id.to_hex())
        );
    }
    s.push_str("</tbody></table></details></section></main></body></html>\n");
    s
}
