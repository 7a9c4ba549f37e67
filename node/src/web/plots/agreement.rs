//! Local against global rank, per task: one row per method of the task's global ranking
//! (board order), its global rank as a hollow diamond and each lab's local rank of it (Tukey
//! HSD, the rank the global fit reads) as a dot in that lab's colour. Dots on the diamond
//! mean the lab agrees with the federation; dots far from it show where labs disagree.

use maud::html;
use rb2_ranker::board::TaskBoard;

use super::{
    FG, LABEL_CHARS, LINE, MUTED, PALETTE, Plot, clean, int_ticks, px, text_width, x_axis,
};

/// Local rankings drawn with their own offset within a row; more share offsets (and colours).
const LANES: usize = 12;
/// Labs named in the legend; the rest are counted.
const LEGEND: usize = 24;

pub(super) fn agreement(t: &TaskBoard) -> Result<Plot, String> {
    let task = t.task.name();
    let Some(r) = t.board.ranking.as_ref().filter(|r| !r.entries.is_empty()) else {
        return Err(format!("no global ranking on {task}"));
    };
    if t.local.is_empty() {
        return Err(format!("no local ranking on {task}"));
    }
    let lanes = t.local.len().min(LANES);
    let row = (10.0 + 6.0 * lanes as f64).max(24.0);
    let n = r.entries.len();
    // Each method's local ranks: (local table index, rank).
    let local: Vec<Vec<(usize, u32)>> = r
        .entries
        .iter()
        .map(|e| {
            t.local
                .iter()
                .enumerate()
                .filter_map(|(k, l)| {
                    l.entries
                        .iter()
                        .find(|x| x.method == e.method)
                        .map(|x| (k, x.rank))
                })
                .collect()
        })
        .collect();
    let max_rank = r
        .entries
        .iter()
        .map(|e| e.rank)
        .chain(local.iter().flatten().map(|(_, r)| *r))
        .max()
        .unwrap_or(1)
        .max(2);
    let labels: Vec<String> = r
        .entries
        .iter()
        .map(|e| clean(&e.label, LABEL_CHARS))
        .collect();
    let left = 16.0 + labels.iter().map(|l| text_width(l)).fold(60.0, f64::max);
    let axis_w = (f64::from(max_rank) * 44.0).clamp(260.0, 560.0);
    let (x0, x1) = (left + 10.0, left + axis_w - 10.0);
    let x =
        |rank: u32| x0 + f64::from(rank.saturating_sub(1)) / f64::from(max_rank - 1) * (x1 - x0);
    let legend: Vec<String> = t
        .local
        .iter()
        .take(LEGEND)
        .map(|l| {
            format!(
                "{} · {}",
                clean(&l.lab_name, LABEL_CHARS),
                clean(&l.campaign, LABEL_CHARS)
            )
        })
        .collect();
    let more = t.local.len().saturating_sub(LEGEND);
    let legend_x = left + axis_w + 16.0;
    let legend_w = 28.0 + legend.iter().map(|l| text_width(l)).fold(120.0, f64::max);
    let top = 62.0;
    let plot_h = n as f64 * row;
    let legend_h = (legend.len() + usize::from(more > 0) + 1) as f64 * 16.0;
    let w = legend_x + legend_w;
    let h = top + plot_h.max(legend_h) + 48.0;
    let ticks: Vec<(f64, String)> = int_ticks(max_rank)
        .into_iter()
        .map(|t| (x(t), t.to_string()))
        .collect();
    let colour = |k: usize| PALETTE.get(k % PALETTE.len()).copied().unwrap_or(FG);
    let title = format!("Local vs global rank · {task}");
    let body = html! {
        g font-size="11" fill=(MUTED) {
            path d="M24 36 L29 41 L24 46 L19 41 Z" fill="none" stroke=(FG) stroke-width="1.5" {}
            text x="36" y="45" { "global rank (board)" }
            circle cx="160" cy="41" r="3.5" fill=(PALETTE[0]) {}
            text x="170" y="45" { "a lab's local rank (Tukey HSD)" }
        }
        @for (i, e) in r.entries.iter().enumerate() {
            @let y0 = top + i as f64 * row;
            @let yc = y0 + row / 2.0;
            g {
                title {
                    (e.label) ": global " (e.rank) "; local "
                    (local[i].iter().map(|(_, r)| r.to_string()).collect::<Vec<_>>().join(", "))
                }
                text x=(px(left - 8.0)) y=(px(yc + 4.0)) text-anchor="end" fill=(FG) { (labels[i]) }
                line x1=(px(x0)) y1=(px(yc)) x2=(px(x1)) y2=(px(yc)) stroke=(LINE) {}
                @for (k, rank) in &local[i] {
                    @let lane = (k % lanes) as f64 - (lanes as f64 - 1.0) / 2.0;
                    circle cx=(px(x(*rank))) cy=(px(yc + lane * 6.0)) r="3.5" fill=(colour(*k))
                        fill-opacity="0.85" {}
                }
                @let cx = x(e.rank);
                path d={ "M" (px(cx)) " " (px(yc - 7.0)) " L" (px(cx + 7.0)) " " (px(yc)) " L"
                    (px(cx)) " " (px(yc + 7.0)) " L" (px(cx - 7.0)) " " (px(yc)) " Z" }
                    fill="none" stroke=(FG) stroke-width="1.5" {}
            }
        }
        (x_axis(top + plot_h + 6.0, x0, x1, &ticks, "rank (1 = best)"))
        g font-size="11" fill=(FG) {
            text x=(px(legend_x)) y=(px(top + 4.0)) fill=(MUTED) { "lab · campaign" }
            @for (k, l) in legend.iter().enumerate() {
                @let y = top + 20.0 + k as f64 * 16.0;
                circle cx=(px(legend_x + 5.0)) cy=(px(y - 4.0)) r="4" fill=(colour(k)) {}
                text x=(px(legend_x + 16.0)) y=(px(y)) { (l) }
            }
            @if more > 0 {
                text x=(px(legend_x)) y=(px(top + 20.0 + legend.len() as f64 * 16.0)) fill=(MUTED) {
                    "and " (more) " more"
                }
            }
        }
    };
    Ok(Plot::new(format!("agreement-{task}"), title, w, h, body))
}
