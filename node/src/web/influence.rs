//! The page's "what the ranking hangs on" section: the node's leave-one-out refits
//! (`crate::influence`) of the board on the page, or that they are under way. A report made
//! for another board is never shown as this board's.

use maud::{Markup, html};
use rb2_store::influence::{Influence, LeftOut, ScopeChange};

use crate::influence::InfluenceState;

fn what(left_out: &LeftOut) -> Markup {
    match left_out {
        LeftOut::Lab { name, .. } => html! { "Without lab " strong { (name) } },
        LeftOut::Campaign { name, campaign, .. } => {
            html! { "Without campaign " strong { (campaign) } " of " (name) }
        }
    }
}

fn rank(r: Option<u32>) -> String {
    r.map_or_else(|| "off the board".to_string(), |v| format!("rank {v}"))
}

fn scope_change(c: &ScopeChange) -> Markup {
    html! {
        li {
            strong { (c.scope) } ": "
            @if c.top_changed() {
                b.err { "the top changes" } " (" (c.top_before.join(", ")) " → "
                @if c.top_after.is_empty() { "none" } @else { (c.top_after.join(", ")) }
                ")"
                @if !c.rank_changes.is_empty() { "; " }
            }
            @for (i, m) in c.rank_changes.iter().enumerate() {
                @if i > 0 { "; " }
                (m.method) " " (rank(m.before)) " → " (rank(m.after))
            }
        }
    }
}

fn refit(r: &Influence) -> Markup {
    html! {
        li {
            (what(&r.left_out))
            ul { @for c in &r.changes { (scope_change(c)) } }
        }
    }
}

/// The section for the board with `digest`, from what the node says of its refits (none
/// when it computes none).
pub fn section(state: &InfluenceState, digest: &str) -> Markup {
    if matches!(state, InfluenceState::Off) {
        return html! {};
    }
    let Some(report) = state.for_board(digest) else {
        return html! {
            section.card id="influence" {
                h2 { "What the ranking hangs on" }
                p { "The leave-one-out refits of this board have not begun yet (they start once the "
                    "board has been still for a few seconds)." }
            }
        };
    };
    let moving: Vec<&Influence> = report
        .refits
        .iter()
        .filter(|r| !r.changes.is_empty())
        .collect();
    let tops = moving.iter().filter(|r| r.changes_top()).count();
    html! {
        section.card id="influence" {
            h2 { "What the ranking hangs on" }
            p.muted.small {
                "The board refitted with each lab's records left out, then with each campaign's "
                "EvalRuns left out, compared scope by scope: a refit that changes the top or a "
                "method's statistical rank names a result the ranking depends on. Computed by this "
                "node in the background; not part of the board's bytes. "
                code { "rb2 influence" } " on an export gives the same refits offline."
            }
            @if !report.complete() {
                p {
                    progress value=(report.refits.len()) max=(report.total.max(1)) {}
                    " " (report.refits.len()) " of " (report.total) " refits done"
                }
            }
            p {
                (report.refits.len()) " refits: " (moving.len()) " change a ranking, "
                (tops) " change a top"
                @if moving.is_empty() && report.complete() {
                    " — no single lab or campaign moves any ranking."
                }
            }
            @if !moving.is_empty() { ul { @for r in &moving { (refit(r)) } } }
            @if report.not_refitted > 0 {
                p.muted.small {
                    (report.not_refitted) " more labs or campaigns are not refitted on this "
                    "page (" code { "[http] influence_refits" } "); " code { "rb2 influence" }
                    " refits them all."
                }
            }
        }
    }
}
