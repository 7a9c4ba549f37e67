//! The validity study's two charts (`rb2 study validity`, `rb2_store::validity`), drawn with
//! the board plots' helpers so they look and escape the same:
//!
//! Both exist per task T and design (`own`: each lab trains its methods; `shared`: every lab
//! evaluates one set of checkpoints).
//!
//! - `study-order-T-DESIGN`: the true order (neutral profile, many episodes) on the left and the
//!   board's order by estimated worth on the right, one line per method between its two
//!   rows. Tied methods (equal means, or equal worths because no lab could separate them) sit
//!   in a grey band and are ordered by the other side, so two lines cross exactly when the
//!   orders disagree on that pair (a discordant pair of Kendall's τ).
//! - `study-scores-T-DESIGN`: each method's raw mean metric at each lab (a dot in the lab's colour)
//!   and under the neutral profile (a hollow diamond), with the spread between labs drawn as
//!   a bar and written as `(max − min) / max`: how far the same method's score moves from
//!   one room to the next.

use maud::html;
use rb2_store::validity::{MethodRow, TaskValidity};

use super::{FG, LABEL_CHARS, LINE, MUTED, PALETTE, Plot, clean, px, text_width, x_axis};

/// Row of each item when sorted by `primary` (descending), ties broken by `secondary`
/// (descending) and then by `name`: with the other side's order as the tie-break, two lines
/// cross exactly when the two orders disagree on a pair.
fn rows_of(primary: &[f64], secondary: &[f64], names: &[&str]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..primary.len()).collect();
    idx.sort_by(|&a, &b| {
        primary[b]
            .total_cmp(&primary[a])
            .then_with(|| secondary[b].total_cmp(&secondary[a]))
            .then_with(|| names[a].cmp(names[b]))
    });
    let mut row = vec![0; primary.len()];
    for (r, i) in idx.into_iter().enumerate() {
        row[i] = r;
    }
    row
}

/// Runs of rows whose values are equal (at least two): (first row, last row).
fn tie_bands(values: &[f64], rows: &[usize]) -> Vec<(usize, usize)> {
    let mut by_row: Vec<(usize, f64)> = rows.iter().copied().zip(values.iter().copied()).collect();
    by_row.sort_by_key(|(r, _)| *r);
    let mut out = Vec::new();
    let mut start = 0;
    for k in 1..=by_row.len() {
        if k == by_row.len() || by_row[k].1 != by_row[start].1 {
            if k - start >= 2 {
                out.push((by_row[start].0, by_row[k - 1].0));
            }
            start = k;
        }
    }
    out
}

fn percent(v: f64) -> String {
    format!("{:.0} %", v * 100.0)
}

fn tau_text(v: Option<f64>) -> String {
    v.map_or_else(|| "undefined".to_string(), |t| format!("{t:.2}"))
}

/// True order against the board's order by worth (methods the board ranks).
pub(super) fn order(t: &TaskValidity, design: &str) -> Result<Plot, String> {
    let task = t.task.name();
    let rows: Vec<&MethodRow> = t
        .methods
        .iter()
        .filter(|m| m.board_log_worth.is_some())
        .collect();
    if rows.len() < 2 {
        return Err(format!("the {task} board ranks fewer than two methods"));
    }
    let truth: Vec<f64> = rows.iter().map(|m| m.neutral_mean).collect();
    let worth: Vec<f64> = rows
        .iter()
        .map(|m| m.board_log_worth.unwrap_or(f64::MIN))
        .collect();
    let names: Vec<&str> = rows.iter().map(|m| m.method.as_str()).collect();
    let left_row = rows_of(&truth, &worth, &names);
    let right_row = rows_of(&worth, &truth, &names);
    let bands = [tie_bands(&truth, &left_row), tie_bands(&worth, &right_row)];
    let n = rows.len();
    let row_h = 26.0;
    let top = 84.0;
    let labels: Vec<String> = rows.iter().map(|m| clean(&m.method, LABEL_CHARS)).collect();
    let left_text: Vec<String> = rows
        .iter()
        .zip(&labels)
        .map(|(m, l)| format!("{l} {:.3}", m.neutral_mean))
        .collect();
    let right_text: Vec<String> = rows
        .iter()
        .zip(&labels)
        .map(|(m, l)| format!("{:+.2} {l}", m.board_log_worth.unwrap_or(0.0)))
        .collect();
    let episodes = rows.iter().map(|m| m.neutral_trials).max().unwrap_or(0);
    let head_left = [
        "true order: neutral profile, mean metric".to_string(),
        format!("{episodes} episodes a method"),
    ];
    let head_right = [
        "board order: Plackett-Luce log-worth".to_string(),
        format!("from {} labs' local rankings", t.tau_labs.len()),
    ];
    let lw = left_text
        .iter()
        .chain(&head_left)
        .map(|s| text_width(s))
        .fold(150.0, f64::max);
    let rw = right_text
        .iter()
        .chain(&head_right)
        .map(|s| text_width(s))
        .fold(150.0, f64::max);
    let (x0, x1) = (24.0 + lw, 24.0 + lw + 220.0);
    let w = x1 + rw + 24.0;
    let y = |row: usize| top + (row as f64 + 0.5) * row_h;
    let h = top + n as f64 * row_h + 40.0;
    let colour = |k: usize| PALETTE.get(k % PALETTE.len()).copied().unwrap_or(FG);
    let title = format!(
        "True vs board order · {task} · {design} · Kendall τ-b {}",
        tau_text(t.tau_board_worth.value)
    );
    let body = html! {
        g font-size="11" fill=(MUTED) {
            text x=(px(x0)) y="46" text-anchor="end" { (head_left[0]) }
            text x=(px(x1)) y="46" { (head_right[0]) }
            text x=(px(x0)) y="62" text-anchor="end" { (head_left[1]) }
            text x=(px(x1)) y="62" { (head_right[1]) }
        }
        g stroke=(LINE) {
            line x1=(px(x0)) y1=(px(top - 6.0)) x2=(px(x0)) y2=(px(h - 34.0)) {}
            line x1=(px(x1)) y1=(px(top - 6.0)) x2=(px(x1)) y2=(px(h - 34.0)) {}
        }
        g fill=(LINE) {
            @for (side, xc) in [(0, x0), (1, x1)] {
                @for (a, b) in &bands[side] {
                    rect x=(px(xc - 8.0)) y=(px(y(*a) - 9.0)) width="16"
                        height=(px(y(*b) - y(*a) + 18.0)) rx="8" {}
                }
            }
        }
        @for k in 0..n {
            @let ya = y(left_row[k]);
            @let yb = y(right_row[k]);
            g {
                title {
                    (rows[k].method) ": true mean " (format!("{:.3}", rows[k].neutral_mean))
                    ", board log-worth " (format!("{:+.3}", rows[k].board_log_worth.unwrap_or(0.0)))
                    " (rank " (rows[k].board_rank.unwrap_or(0)) ")"
                }
                line x1=(px(x0)) y1=(px(ya)) x2=(px(x1)) y2=(px(yb)) stroke=(colour(k))
                    stroke-width="2" {}
                circle cx=(px(x0)) cy=(px(ya)) r="4" fill=(colour(k)) {}
                circle cx=(px(x1)) cy=(px(yb)) r="4" fill=(colour(k)) {}
                text x=(px(x0 - 14.0)) y=(px(ya + 4.0)) text-anchor="end" fill=(FG) { (left_text[k]) }
                text x=(px(x1 + 14.0)) y=(px(yb + 4.0)) fill=(FG) { (right_text[k]) }
            }
        }
        text x=(px((x0 + x1) / 2.0)) y=(px(h - 14.0)) font-size="11" fill=(MUTED) text-anchor="middle" {
            "crossing lines: pairs the two orders disagree on; grey bands: ties"
        }
    };
    Ok(Plot::new(
        format!("study-order-{task}-{design}"),
        title,
        w,
        h,
        body,
    ))
}

/// Each method's raw score at each lab and under the neutral profile.
pub(super) fn scores(t: &TaskValidity, labs: &[String], design: &str) -> Result<Plot, String> {
    let task = t.task.name();
    if t.methods.is_empty() {
        return Err(format!("no methods on {task}"));
    }
    let n = t.methods.len();
    let labels: Vec<String> = t
        .methods
        .iter()
        .map(|m| clean(&m.method, LABEL_CHARS))
        .collect();
    let left = 16.0 + labels.iter().map(|l| text_width(l)).fold(60.0, f64::max);
    let hi = t
        .methods
        .iter()
        .flat_map(|m| m.labs.iter().map(|s| s.mean).chain([m.neutral_mean]))
        .fold(0.0, f64::max);
    // The axis ends at the next tenth above every mean (at least 0.1, at most 1).
    let x_max = ((hi * 10.0).ceil() / 10.0).clamp(0.1, 1.0);
    let axis_w = 420.0;
    let (x0, x1) = (left + 10.0, left + 10.0 + axis_w);
    let x = |v: f64| x0 + (v.clamp(0.0, x_max) / x_max) * (x1 - x0);
    let spread_x = x1 + 16.0;
    let legend_x = spread_x + 90.0;
    let legend: Vec<String> = labs.iter().map(|l| clean(l, LABEL_CHARS)).collect();
    let legend_w = 28.0 + legend.iter().map(|l| text_width(l)).fold(120.0, f64::max);
    let w = legend_x + legend_w;
    let row = 30.0;
    let top = 62.0;
    let plot_h = n as f64 * row;
    let legend_h = (legend.len() + 2) as f64 * 16.0;
    let h = top + plot_h.max(legend_h) + 48.0;
    let ticks: Vec<(f64, String)> = (0..=5)
        .map(|i| {
            let v = x_max * f64::from(i) / 5.0;
            (x(v), format!("{v:.2}"))
        })
        .collect();
    let colour = |k: usize| PALETTE.get(k % PALETTE.len()).copied().unwrap_or(FG);
    let title = format!(
        "Raw scores per lab · {task} · {design} · {} of {} scoring methods shift ≥ 20 % between labs",
        t.shifted_methods, t.scoring_methods
    );
    let body = html! {
        g font-size="11" fill=(MUTED) {
            path d="M24 36 L29 41 L24 46 L19 41 Z" fill="none" stroke=(FG) stroke-width="1.5" {}
            text x="36" y="45" { "neutral profile (the true score)" }
            circle cx="230" cy="41" r="4" fill=(PALETTE[0]) {}
            text x="240" y="45" { "a lab's mean over its campaign" }
            text x=(px(spread_x)) y="45" { "spread" }
        }
        @for (i, m) in t.methods.iter().enumerate() {
            @let yc = top + i as f64 * row + row / 2.0;
            g {
                title {
                    (m.method) ": neutral " (format!("{:.3}", m.neutral_mean)) "; "
                    (m.labs.iter().map(|s| format!("{} {:.3}", s.lab, s.mean)).collect::<Vec<_>>().join(", "))
                }
                text x=(px(left - 8.0)) y=(px(yc + 4.0)) text-anchor="end" fill=(FG) { (labels[i]) }
                line x1=(px(x0)) y1=(px(yc)) x2=(px(x1)) y2=(px(yc)) stroke=(LINE) {}
                line x1=(px(x(m.lab_range.0))) y1=(px(yc)) x2=(px(x(m.lab_range.1))) y2=(px(yc))
                    stroke=(MUTED) stroke-width="3" stroke-opacity="0.5" {}
                @for (k, s) in m.labs.iter().enumerate() {
                    // Each lab a little above or below the line, so equal means stay visible.
                    @let lane = k as f64 - (m.labs.len() as f64 - 1.0) / 2.0;
                    circle cx=(px(x(s.mean))) cy=(px(yc + lane * 5.0)) r="4.5" fill=(colour(k))
                        fill-opacity="0.85" {}
                }
                @let cx = x(m.neutral_mean);
                path d={ "M" (px(cx)) " " (px(yc - 7.0)) " L" (px(cx + 7.0)) " " (px(yc)) " L"
                    (px(cx)) " " (px(yc + 7.0)) " L" (px(cx - 7.0)) " " (px(yc)) " Z" }
                    fill="none" stroke=(FG) stroke-width="1.5" {}
                text x=(px(spread_x)) y=(px(yc + 4.0)) font-size="11" fill=(FG) {
                    (m.lab_spread.map_or_else(|| "–".to_string(), percent))
                }
            }
        }
        (x_axis(top + plot_h + 6.0, x0, x1, &ticks, "mean metric (0 = fail, 1 = the task's goal)"))
        g font-size="11" fill=(FG) {
            text x=(px(legend_x)) y=(px(top + 4.0)) fill=(MUTED) { "lab" }
            @for (k, l) in legend.iter().enumerate() {
                @let y = top + 20.0 + k as f64 * 16.0;
                circle cx=(px(legend_x + 5.0)) cy=(px(y - 4.0)) r="4" fill=(colour(k)) {}
                text x=(px(legend_x + 16.0)) y=(px(y)) { (l) }
            }
        }
    };
    Ok(Plot::new(
        format!("study-scores-{task}-{design}"),
        title,
        w,
        h,
        body,
    ))
}
