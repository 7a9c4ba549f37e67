//! Global ranks with intervals, one row per ranked method in board order: the significance
//! rank (1 + methods significantly better, Holm-adjusted Wald tests) with its lab-cluster
//! bootstrap interval, and from ranking version 3 the position by worth with its interval
//! (how firmly the data place the method, where the rank says what is significant).

use maud::html;
use rb2_ranker::board::ScopeBoard;

use super::{
    CHAR_W, FG, LABEL_CHARS, LINE, MUTED, Plot, clean, int_ticks, px, scope_name, text_width,
    x_axis,
};
use crate::web::format::interval;

const ROW: f64 = 26.0;
const RANK: &str = "#4161a8";
const POSITION: &str = "#d9822b";

pub(super) fn ranks(scope: &ScopeBoard) -> Result<Plot, String> {
    let name = scope_name(scope);
    let Some(r) = scope.ranking.as_ref().filter(|r| !r.entries.is_empty()) else {
        return Err(format!("no global ranking on {name}"));
    };
    let n = r.entries.len() as u32;
    let labels: Vec<String> = r
        .entries
        .iter()
        .map(|e| clean(&e.label, LABEL_CHARS))
        .collect();
    let positions = r.entries.iter().any(|e| e.position.is_some());
    let notes: Vec<String> = r
        .entries
        .iter()
        .map(|e| {
            let mut s = format!(
                "rank {} {}",
                e.statistical_rank,
                interval(e.rank_lower, e.rank_upper)
            );
            if e.rank != e.statistical_rank {
                s.push_str(&format!(" (board {})", e.rank));
            }
            if let Some(p) = e.position {
                s.push_str(&format!(
                    " · position {p} {}",
                    interval(e.position_lower, e.position_upper)
                ));
            }
            s
        })
        .collect();
    let left = 16.0 + labels.iter().map(|l| text_width(l)).fold(60.0, f64::max);
    let axis_w = (f64::from(n) * 40.0).clamp(240.0, 560.0);
    let note_w = 16.0
        + notes
            .iter()
            .map(|s| s.chars().count() as f64 * CHAR_W * 0.95)
            .fold(0.0, f64::max);
    let top = 62.0;
    let w = left + axis_w + note_w + 12.0;
    let h = top + f64::from(n) * ROW + 48.0;
    let (x0, x1) = (left + 10.0, left + axis_w - 10.0);
    let x = |rank: u32| {
        if n <= 1 {
            (x0 + x1) / 2.0
        } else {
            x0 + f64::from(rank.saturating_sub(1)) / f64::from(n - 1) * (x1 - x0)
        }
    };
    let ticks: Vec<(f64, String)> = int_ticks(n)
        .into_iter()
        .map(|t| (x(t), t.to_string()))
        .collect();
    let title = format!("Global ranks · {name}");
    let body = html! {
        // Legend.
        g font-size="11" fill=(MUTED) {
            line x1="14" y1="40" x2="34" y2="40" stroke=(RANK) stroke-width="6" stroke-linecap="round" {}
            circle cx="24" cy="40" r="4" fill=(FG) {}
            text x="42" y="44" { "rank (1 + methods significantly better) and its bootstrap interval" }
            @if positions {
                line x1="14" y1="54" x2="34" y2="54" stroke=(POSITION) stroke-width="4" stroke-linecap="round" {}
                path d="M24 50 L28 54 L24 58 L20 54 Z" fill=(FG) {}
                text x="42" y="58" { "position by worth and its bootstrap interval" }
            }
        }
        @for (i, e) in r.entries.iter().enumerate() {
            @let y = top + 8.0 + i as f64 * ROW + ROW / 2.0;
            @let (yr, yp) = if positions { (y - 4.0, y + 5.0) } else { (y, y) };
            g {
                title { (e.label) }
                text x=(px(left - 8.0)) y=(px(y + 4.0)) text-anchor="end" fill=(FG) { (labels[i]) }
                line x1=(px(x0)) y1=(px(y)) x2=(px(x1)) y2=(px(y)) stroke=(LINE) stroke-width="1" {}
                @if let (Some(lo), Some(hi)) = (e.rank_lower, e.rank_upper) {
                    line x1=(px(x(lo))) y1=(px(yr)) x2=(px(x(hi))) y2=(px(yr)) stroke=(RANK)
                        stroke-width="6" stroke-linecap="round" {}
                }
                circle cx=(px(x(e.statistical_rank))) cy=(px(yr)) r="4" fill=(FG) {}
                @if let Some(p) = e.position {
                    @if let (Some(lo), Some(hi)) = (e.position_lower, e.position_upper) {
                        line x1=(px(x(lo))) y1=(px(yp)) x2=(px(x(hi))) y2=(px(yp)) stroke=(POSITION)
                            stroke-width="4" stroke-linecap="round" {}
                    }
                    @let (cx, cy) = (x(p), yp);
                    path d={ "M" (px(cx)) " " (px(cy - 4.0)) " L" (px(cx + 4.0)) " " (px(cy)) " L"
                        (px(cx)) " " (px(cy + 4.0)) " L" (px(cx - 4.0)) " " (px(cy)) " Z" } fill=(FG) {}
                }
                text x=(px(left + axis_w + 8.0)) y=(px(y + 4.0)) font-size="11" fill=(MUTED) { (notes[i]) }
            }
        }
        (x_axis(top + 12.0 + f64::from(n) * ROW, x0, x1, &ticks, "rank (1 = best)"))
    };
    Ok(Plot::new(format!("ranks-{name}"), title, w, h, body))
}
