//! Each method's metric distribution, per task and lab: one panel per local ranking (lab and
//! campaign), one row per method in local-rank order, with a 20-bin histogram of its counted
//! test trials over [0, 1], its mean (the dark tick) and the local ranking's interval for the
//! mean (the line under it). The trials are those the local ranking counted
//! (`rb2_ranker::board::Samples`); without them only the mean and interval are drawn.

use maud::html;
use rb2_ranker::board::{MethodState, Samples, TaskBoard};

use super::{FG, LABEL_CHARS, LINE, MUTED, PALETTE, Plot, clean, px, text_width, x_axis};

/// Histogram bins over [0, 1].
pub const BINS: usize = 20;
const ROW: f64 = 30.0;
const HEAD: f64 = 24.0;
const PLOT_W: f64 = 320.0;

/// Counts of `values` in `BINS` equal bins over [0, 1] (1 falls in the last).
pub(super) fn histogram(values: &[f64]) -> [u32; BINS] {
    let mut out = [0u32; BINS];
    for v in values {
        let i = (v.clamp(0.0, 1.0) * BINS as f64).floor() as usize;
        if let Some(c) = out.get_mut(i.min(BINS - 1)) {
            *c += 1;
        }
    }
    out
}

pub(super) fn metrics(t: &TaskBoard, samples: Option<&Samples>) -> Result<Plot, String> {
    let task = t.task.name();
    if t.local.is_empty() {
        return Err(format!("no local ranking on {task}"));
    }
    let label = |l: &str, pending: bool| {
        let s = clean(l, LABEL_CHARS);
        if pending { format!("{s} (pending)") } else { s }
    };
    let left = 16.0
        + t.local
            .iter()
            .flat_map(|l| l.entries.iter())
            .map(|e| text_width(&label(&e.label, e.state == MethodState::Pending)))
            .fold(80.0, f64::max);
    let (x0, x1) = (left, left + PLOT_W);
    let x = |v: f64| x0 + v.clamp(0.0, 1.0) * (x1 - x0);
    let note_w = 250.0;
    let top = 48.0;
    let rows: usize = t.local.iter().map(|l| l.entries.len()).sum();
    let body_h = t.local.len() as f64 * HEAD + rows as f64 * ROW;
    let w = x1 + 16.0 + note_w;
    let h = top + body_h + 52.0;
    let title = format!("Metric distributions · {task}");
    let ticks: Vec<(f64, String)> = [0.0, 0.25, 0.5, 0.75, 1.0]
        .iter()
        .map(|v| (x(*v), format!("{v}")))
        .collect();
    let bin_w = (x1 - x0) / BINS as f64;
    // Each panel's top: the heads and rows before it.
    let mut panel_top = Vec::with_capacity(t.local.len());
    let mut y = top;
    for l in &t.local {
        panel_top.push(y);
        y += HEAD + l.entries.len() as f64 * ROW;
    }
    let body = html! {
        text x="12" y="40" font-size="11" fill=(MUTED) {
            "Counted test trials per lab and campaign: histogram over [0, 1], mean (tick) and its interval (line)"
            @if samples.is_none() { "; trials not at hand, means and intervals only" }
        }
        g stroke=(LINE) stroke-width="1" {
            @for (tx, _) in &ticks {
                line x1=(px(*tx)) y1=(px(top)) x2=(px(*tx)) y2=(px(top + body_h)) {}
            }
        }
        @for (k, l) in t.local.iter().enumerate() {
            @let py = panel_top.get(k).copied().unwrap_or(top);
            @let colour = PALETTE.get(k % PALETTE.len()).copied().unwrap_or(FG);
            @let group = samples.and_then(|s| s.group(t.task, &l.lab, &l.campaign));
            g {
                title { (l.lab_name) " · " (l.campaign) }
                text x="12" y=(px(py + 17.0)) font-weight="600" fill=(FG) {
                    (clean(&l.lab_name, LABEL_CHARS)) " · " (clean(&l.campaign, LABEL_CHARS))
                }
            }
            @for (i, e) in l.entries.iter().enumerate() {
                @let y = py + HEAD + i as f64 * ROW + ROW / 2.0;
                @let values = group.and_then(|g| g.methods.get(&e.method));
                g {
                    title { (e.label) " · " (l.lab_name) " · " (l.campaign) }
                    text x=(px(left - 8.0)) y=(px(y + 4.0)) text-anchor="end" fill=(FG) {
                        (label(&e.label, e.state == MethodState::Pending))
                    }
                    line x1=(px(x0)) y1=(px(y + 9.0)) x2=(px(x1)) y2=(px(y + 9.0)) stroke=(LINE) {}
                    @if let Some(v) = values {
                        @let counts = histogram(v);
                        @let peak = counts.iter().copied().max().unwrap_or(0).max(1);
                        g fill=(colour) fill-opacity="0.55" {
                            @for (b, c) in counts.iter().enumerate() {
                                @if *c > 0 {
                                    @let bh = f64::from(*c) / f64::from(peak) * 20.0;
                                    rect x=(px(x0 + b as f64 * bin_w + 0.5)) y=(px(y + 9.0 - bh))
                                        width=(px(bin_w - 1.0)) height=(px(bh)) {}
                                }
                            }
                        }
                    }
                    @if let (Some(lo), Some(hi)) = (e.ci_lower, e.ci_upper) {
                        line x1=(px(x(lo))) y1=(px(y + 12.0)) x2=(px(x(hi))) y2=(px(y + 12.0))
                            stroke=(FG) stroke-width="2" {}
                    }
                    line x1=(px(x(e.mean))) y1=(px(y - 13.0)) x2=(px(x(e.mean))) y2=(px(y + 14.0))
                        stroke=(FG) stroke-width="2" {}
                    text x=(px(x1 + 12.0)) y=(px(y + 4.0)) font-size="11" fill=(MUTED) {
                        "rank " (e.rank) " · n " (e.n) " · mean " (format!("{:.3}", e.mean))
                        @if let (Some(lo), Some(hi)) = (e.ci_lower, e.ci_upper) {
                            " [" (format!("{lo:.3}")) ", " (format!("{hi:.3}")) "]"
                        }
                    }
                }
            }
        }
        (x_axis(top + body_h + 6.0, x0, x1, &ticks, "metric (normalised, 1 = best)"))
    };
    Ok(Plot::new(format!("metrics-{task}"), title, w, h, body))
}
