//! The leaderboard page: one self-contained HTML document (inline CSS and SVG, no scripts,
//! no external assets), so it renders the same from a lab's node, a saved file or an
//! air-gapped machine. The plots (`super::plots`) are inline SVG under each scope. Every record-derived string comes from other labs' signed records, so
//! the page is built with maud, which escapes every interpolated value by construction:
//! markup can only come from the templates below.

use maud::{DOCTYPE, Markup, PreEscaped, html};
use rb2_ranker::board::{
    Board, LocalTable, MethodState, MethodStatus, RankingRow, RankingTable, Samples, ScopeBoard,
};

use super::format::{interval, num, utc};
use super::plots::{PlotSet, plots, scope_name};
use crate::campaigns::{CampaignProgress, CampaignState};
use crate::influence::InfluenceState;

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
.plots { display:flex; flex-wrap:wrap; gap:12px; margin:12px 0 4px; }
.plots figure { margin:0; max-width:100%; border:1px solid var(--line); border-radius:6px; overflow:hidden; }
.plots svg { display:block; max-width:100%; height:auto; }
"#;

/// The plots named `names` that `set` has, side by side.
fn figures(set: &PlotSet, names: &[String]) -> Markup {
    html! {
        @let found: Vec<_> = names.iter().filter_map(|n| set.get(n)).collect();
        @if !found.is_empty() {
            div.plots {
                @for p in found { figure id={ "plot-" (p.name) } { (p.inline()) } }
            }
        }
    }
}

fn scope_figures(set: &PlotSet, s: &ScopeBoard) -> Markup {
    let name = scope_name(s);
    figures(set, &[format!("ranks-{name}"), format!("wins-{name}")])
}

fn pill(s: MethodState) -> Markup {
    let class = match s {
        MethodState::Baseline => "baseline",
        MethodState::Verified => "verified",
        MethodState::AwaitingSecondLab => "awaiting_second_lab",
        MethodState::Pending => "pending",
    };
    html! { span class={ "pill " (class) } { (s.as_str()) } }
}

/// A rank-interval strip: the track spans ranks 1..=n, the bar the bootstrap interval, the
/// dot the board rank.
fn rank_svg(e: &RankingRow, n: usize) -> Markup {
    let (w, h, pad) = (140.0, 14.0, 6.0);
    let n = n.max(2) as f64;
    let x = |r: u32| pad + (f64::from(r) - 1.0) / (n - 1.0) * (w - 2.0 * pad);
    let f = |v: f64| format!("{v:.1}");
    html! {
        svg width=(w) height=(h) viewBox={ "0 0 " (w) " " (h) } role="img" aria-label="rank interval" {
            line x1=(pad) y1="7" x2=(w - pad) y2="7" stroke="#d9dee4" stroke-width="2" {}
            @if let (Some(lo), Some(hi)) = (e.rank_lower, e.rank_upper) {
                line x1=(f(x(lo))) y1="7" x2=(f(x(hi))) y2="7" stroke="#7d93c4"
                    stroke-width="6" stroke-linecap="round" {}
            }
            circle cx=(f(x(e.statistical_rank))) cy="7" r="4" fill="#20293a" {}
        }
    }
}

/// "2 [1, 4]": the position by worth and its bootstrap interval ("–" on boards before
/// ranking version 3, which do not carry it).
fn position(e: &RankingRow) -> String {
    match e.position {
        Some(p) => format!("{p} {}", interval(e.position_lower, e.position_upper)),
        None => "–".to_string(),
    }
}

fn ranking_table(r: &RankingTable) -> Markup {
    let n = r.entries.len();
    html! {
        table {
            thead { tr {
                th.n { "Rank" } th { "Method" } th { "State" } th { "Rank interval (bootstrap)" }
                th {} th.n { "Position by worth (bootstrap)" } th.n { "Worth" } th.n { "Log-worth ± SE" } th.n { "Quasi-SE" }
                th.n { "Local rankings" }
            } }
            tbody {
                @for e in &r.entries {
                    tr class=[(e.state == MethodState::AwaitingSecondLab).then_some("held")] {
                        td.n {
                            (e.rank)
                            @if e.rank != e.statistical_rank {
                                " " span.muted.small title="statistical rank" { "(" (e.statistical_rank) ")" }
                            }
                        }
                        td.m { (e.label) }
                        td { (pill(e.state)) }
                        td { (interval(e.rank_lower, e.rank_upper)) }
                        td { (rank_svg(e, n)) }
                        td.n { (position(e)) }
                        td.n { (num(e.worth, 3)) }
                        td.n { (num(e.log_worth, 3)) " ± " (num(e.log_worth_se, 3)) }
                        td.n { (num(e.quasi_se, 3)) }
                        td.n { (e.n_local_rankings) }
                    }
                }
            }
        }
        p.muted.small {
            (r.n_local_rankings) " local rankings from " (r.labs.len()) " labs · npseudo "
            (r.npseudo) " · " (r.bootstrap_replicates) " bootstrap replicates ("
            (r.bootstrap_failed) " failed)"
            @if !r.standard_errors { " · information singular: no standard errors" }
            ". Rank = 1 + the number of methods significantly better (Holm-adjusted Wald tests). "
            "Position = 1 + the number of methods with a larger estimated worth; its bootstrap "
            "interval (labs resampled) shows how firmly the data place the method. A wide one "
            "next to a rank of 1 [1, 1] means the data cannot yet tell it from its neighbours: "
            "more labs or trials are needed, not that it is certainly first."
        }
    }
}

fn scope(s: &ScopeBoard) -> Markup {
    html! {
        @match (&s.ranking, &s.error) {
            (Some(r), _) => (ranking_table(r)),
            (None, Some(e)) => p.err { "No ranking: " (e) },
            (None, None) => p.muted {
                "No ranking yet: no local ranking compares two verified methods."
            },
        }
        @if !s.suggested.is_empty() {
            h3 { "Suggested baselines" }
            div.sugg {
                @for (i, x) in s.suggested.iter().enumerate() {
                    div { b { (i + 1) ". " (x.label) } " " (pill(x.state)) }
                }
            }
        }
        @if !s.pending.is_empty() {
            h3 { "Not on the board" }
            table {
                thead { tr { th { "Method" } th { "State" } th { "Why" } } }
                tbody {
                    @for p in &s.pending {
                        tr { td.m { (p.label) } td { (pill(p.state)) } td { (p.reason) } }
                    }
                }
            }
        }
    }
}

fn local(l: &LocalTable) -> Markup {
    html! {
        div.local {
            b { (l.lab_name) } " " span.muted { "· " (l.campaign) }
            table {
                thead { tr {
                    th.n { "Rank" } th { "Method" } th { "Group" } th.n { "Mean [CI]" } th.n { "n" }
                } }
                tbody {
                    @for e in &l.entries {
                        tr {
                            td.n { (e.rank) }
                            td.m {
                                (e.label)
                                @if e.state == MethodState::Pending {
                                    " " span.muted.small { "(pending)" }
                                }
                            }
                            td { code { (e.letters) } }
                            td.n {
                                (format!("{:.3}", e.mean)) " "
                                span.muted.small { "[" (num(e.ci_lower, 3)) ", " (num(e.ci_upper, 3)) "]" }
                            }
                            td.n { (e.n) }
                        }
                    }
                }
            }
        }
    }
}

fn method_row(m: &MethodStatus) -> Markup {
    html! {
        tr {
            td.m { (m.label) br; code.muted title=(m.method.to_hex()) { (m.method.short()) } }
            td { (pill(m.state)) }
            td {
                (m.proposer_name)
                @if m.proposer.is_some() { " " span.muted { "(" (m.proposer_org) ")" } }
            }
            td.small {
                @if m.registered_ms == 0 { "genesis" } @else { (utc(m.registered_ms)) " UTC" }
            }
            td {
                @if m.verifiers.is_empty() { "–" }
                @for (i, v) in m.verifiers.iter().enumerate() {
                    @if i > 0 { br; }
                    (v.lab_name) " "
                    span.muted {
                        "(" (v.org) "; "
                        (v.tasks.iter().map(|t| t.name()).collect::<Vec<_>>().join(", ")) ")"
                    }
                }
            }
            td.small {
                @for (i, r) in m.reasons.iter().enumerate() {
                    @if i > 0 { br; }
                    (r)
                }
            }
        }
    }
}

/// The campaigns this node runs for its lab: a progress bar per campaign and per method.
fn campaigns(list: &[CampaignProgress]) -> Markup {
    html! {
        section.card id="campaigns" {
            h2 { "Campaigns on this node" }
            p.muted.small {
                "Trials run on this lab's robot (or its simulator); each method's EvalRun is "
                "signed as soon as all its trials are done. Not part of the board until signed."
            }
            @for c in list {
                h3 {
                    (c.campaign) " · " (c.task.name()) " · profile " (c.profile) " · "
                    @match &c.state {
                        CampaignState::Running => "running",
                        CampaignState::Finished => "finished",
                        CampaignState::Failed(_) => b.err { "failed" },
                    }
                }
                p {
                    progress value=(c.done) max=(c.total.max(1)) {}
                    " " (c.done) " / " (c.total) " trials"
                    @if let (Some(eta), CampaignState::Running) = (c.eta_s, &c.state) {
                        " · about " (super::format::duration_s(eta)) " left"
                    }
                }
                @if let CampaignState::Failed(why) = &c.state { p.err.small { (why) } }
                table {
                    thead { tr { th { "Method" } th.n { "Trials" } th { "Signed" } } }
                    tbody {
                        @for m in &c.methods {
                            tr {
                                td.m { (m.name) }
                                td.n { (m.done) " / " (m.total) }
                                td { @if m.submitted { "yes" } @else { "–" } }
                            }
                        }
                    }
                }
            }
        }
    }
}

/// The whole page, from the board alone (the distribution plots show means and intervals).
pub fn render_html(board: &Board) -> String {
    render_page(board, None, &[], &InfluenceState::Off)
}

/// The page before the node's first board is derived: it says so and reloads itself.
pub fn render_deriving() -> String {
    html! {
        (DOCTYPE)
        html lang="en" {
            head {
                meta charset="utf-8";
                meta http-equiv="refresh" content="2";
                title { "RB2 leaderboard · deriving" }
                style { (PreEscaped(STYLE)) }
            }
            body {
                header { h1 { "RB2 leaderboard" } }
                main {
                    section.card {
                        p { "The node started recently and is deriving its first board from its log. "
                            "This page reloads itself." }
                    }
                }
            }
        }
    }
    .into_string()
}

/// The whole page, with the node's running campaigns (if any) above the board, and the
/// plots, their distributions drawn from `samples` (the trials the board counted), and the
/// node's leave-one-out refits (`influence`, if it computes them) below the scopes.
pub fn render_page(
    board: &Board,
    samples: Option<&Samples>,
    running: &[CampaignProgress],
    influence: &InfluenceState,
) -> String {
    let digest = board.digest();
    let plots = plots(board, samples, None);
    let page = html! {
        (DOCTYPE)
        html lang="en" {
            head {
                meta charset="utf-8";
                meta name="viewport" content="width=device-width, initial-scale=1";
                // No icon to fetch: the page asks for nothing beyond itself.
                link rel="icon" href="data:,";
                title { "RB2 leaderboard · " (board.federation_name) }
                style { (PreEscaped(STYLE)) }
            }
            body {
                header {
                    h1 { "RB2 leaderboard · " (board.federation_name) }
                    div.meta {
                        "federation " code { (board.federation.short()) }
                        " · algorithm v" (board.algorithm_version) " · α = " (board.alpha)
                        " · " (board.labs.len()) " labs · " (board.counts.eval_runs)
                        " counted runs · " (board.counts.test_trials) " test trials"
                        br; "board digest " code { (digest) }
                    }
                }
                main {
                    @if !running.is_empty() { (campaigns(running)) }
                    section.card {
                        h2 { "Overall" } (scope(&board.overall)) (scope_figures(&plots, &board.overall))
                    }
                    @for t in &board.tasks {
                        section.card id=(t.task.name()) {
                            h2 { (t.task.name()) }
                            p.muted.small {
                                "protocol v" (t.protocol_version)
                                @if let Some(n) = t.reduced_test_set {
                                    " · " strong { "reduced test set of " (n) " instances" }
                                    " (a demo federation, not RB2's full protocol)"
                                }
                                " · an independent lab verifies a method here with at least "
                                (t.min_test_trials) " test trials"
                            }
                            (scope(&t.board))
                            (figures(&plots, &[
                                format!("ranks-{}", t.task.name()),
                                format!("wins-{}", t.task.name()),
                                format!("metrics-{}", t.task.name()),
                                format!("agreement-{}", t.task.name()),
                            ]))
                            @if !t.local.is_empty() || !t.local_failures.is_empty() {
                                details open {
                                    summary {
                                        "Local rankings per lab (" (t.local.len())
                                        ") · Tukey-Kramer HSD at α = " (board.alpha)
                                        "; methods sharing a group letter do not differ significantly"
                                    }
                                    div.grid { @for l in &t.local { (local(l)) } }
                                    @for f in &t.local_failures {
                                        p.err.small {
                                            "No local ranking for " (f.lab.short()) " · "
                                            (f.campaign) ": " (f.error)
                                        }
                                    }
                                }
                            }
                        }
                    }
                    (super::influence::section(influence, &digest))
                    section.card {
                        h2 { "Methods" }
                        table {
                            thead { tr {
                                th { "Method" } th { "State" } th { "Proposer" } th { "Registered" }
                                th { "Verified by" } th { "Why not (yet) on the board" }
                            } }
                            tbody { @for m in &board.methods { (method_row(m)) } }
                        }
                    }
                    section.card {
                        h2 { "Labs" }
                        table {
                            thead { tr {
                                th { "Lab" } th { "Org" } th { "Robot" } th { "Certified" }
                                th { "Equivocated" } th.n { "Counted runs" }
                            } }
                            tbody {
                                @for l in &board.labs {
                                    tr {
                                        td.m {
                                            @if l.name.is_empty() { "(no certificate)" } @else { (l.name) }
                                            br; code.muted { (l.lab.short()) }
                                        }
                                        td { (l.org) }
                                        td.small { (l.robot) }
                                        td { @if l.certified { "yes" } @else { b.err { "no" } } }
                                        td {
                                            @match l.equivocated_at {
                                                Some(q) => b.err { "at seq " (q) },
                                                None => "–",
                                            }
                                        }
                                        td.n { (l.eval_runs) }
                                    }
                                }
                            }
                        }
                    }
                    section.card {
                        h2 { "Cut and digest" }
                        p {
                            "This board is a pure function of the signed records up to this cut and algorithm v"
                            (board.algorithm_version) "; any peer, or " code { "rb2 reproduce" }
                            " on an export, derives the same bytes."
                        }
                        p {
                            "board digest " code { (digest) } br;
                            "cut digest " code { (board.cut.digest) } " · " (board.counts.records)
                            " records · " (board.cut.heads.len()) " feeds"
                        }
                        @if !board.counts.excluded.is_empty() {
                            h3 { "Left out" }
                            table { tbody {
                                @for (why, n) in &board.counts.excluded {
                                    tr { td { (why) } td.n { (n) } }
                                }
                            } }
                        }
                        details {
                            summary { "Feed heads" }
                            table {
                                thead { tr { th { "Lab" } th.n { "Seq" } th { "Head record" } } }
                                tbody {
                                    @for h in &board.cut.heads {
                                        tr {
                                            td { code { (h.lab.to_hex()) } }
                                            td.n { (h.seq) }
                                            td { code { (h.id.to_hex()) } }
                                        }
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
    };
    page.into_string() + "\n"
}
