//! The pairwise win-probability matrix of a scope's Plackett-Luce fit: cell (i, j) is
//! P(i beats j) = w_i / (w_i + w_j), from the fitted worths the board carries (their shares
//! of the total; the ratio does not depend on the scale). Rows and columns in board order.

use maud::html;
use rb2_ranker::board::ScopeBoard;

use super::{FG, LABEL_CHARS, MUTED, Plot, clean, px, scope_name, text_width};

/// Methods drawn at most (the first in board order): a matrix of n² cells, kept readable and
/// its size bounded whatever the number of methods registered.
pub const MAX_METHODS: usize = 30;
const CELL: f64 = 36.0;

/// P(a beats b) from worths, when defined.
pub(super) fn win_probability(a: f64, b: f64) -> Option<f64> {
    let s = a + b;
    (s > 0.0 && s.is_finite() && a >= 0.0 && b >= 0.0).then(|| a / s)
}

/// The cell's fill: red (0) through near-white (0.5) to blue (1), and a text colour that reads
/// on it.
fn colour(p: f64) -> (String, &'static str) {
    let (lo, mid, hi) = (
        [178.0, 24.0, 43.0],
        [247.0, 247.0, 247.0],
        [33.0, 102.0, 172.0],
    );
    let p = p.clamp(0.0, 1.0);
    let (a, b, t) = if p < 0.5 {
        (lo, mid, p * 2.0)
    } else {
        (mid, hi, (p - 0.5) * 2.0)
    };
    let c: Vec<u8> = (0..3)
        .map(|k| (a[k] + (b[k] - a[k]) * t).round().clamp(0.0, 255.0) as u8)
        .collect();
    let text = if (p - 0.5).abs() > 0.3 { "#ffffff" } else { FG };
    (format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2]), text)
}

pub(super) fn wins(scope: &ScopeBoard) -> Result<Plot, String> {
    let name = scope_name(scope);
    let Some(r) = &scope.ranking else {
        return Err(format!("no global ranking on {name}"));
    };
    let rows: Vec<(&str, f64)> = r
        .entries
        .iter()
        .filter_map(|e| e.worth.map(|w| (e.label.as_str(), w)))
        .collect();
    if rows.len() < 2 {
        return Err(format!(
            "fewer than two methods with a fitted worth on {name}"
        ));
    }
    let cut = rows.len().saturating_sub(MAX_METHODS);
    let rows: Vec<(&str, f64)> = rows.into_iter().take(MAX_METHODS).collect();
    let n = rows.len();
    let labels: Vec<String> = rows
        .iter()
        .enumerate()
        .map(|(i, (l, _))| format!("{} {}", i + 1, clean(l, LABEL_CHARS)))
        .collect();
    let left = 16.0 + labels.iter().map(|l| text_width(l)).fold(60.0, f64::max);
    let top = 66.0;
    let grid = n as f64 * CELL;
    let w = (left + grid + 16.0).max(520.0);
    let h = top + grid + if cut > 0 { 44.0 } else { 28.0 };
    let title = format!("Win probabilities · {name}");
    let body = html! {
        text x="12" y="42" font-size="11" fill=(MUTED) {
            "P(row beats column) = w_row / (w_row + w_column), from the Plackett-Luce worths"
        }
        g font-size="11" fill=(MUTED) text-anchor="middle" {
            @for j in 0..n {
                text x=(px(left + (j as f64 + 0.5) * CELL)) y=(px(top - 6.0)) { (j + 1) }
            }
        }
        @for (i, (label, wi)) in rows.iter().enumerate() {
            @let y = top + i as f64 * CELL;
            g {
                title { (label) }
                text x=(px(left - 8.0)) y=(px(y + CELL / 2.0 + 4.0)) text-anchor="end" fill=(FG) { (labels[i]) }
            }
            @for (j, (other, wj)) in rows.iter().enumerate() {
                @let x = left + j as f64 * CELL;
                @if i == j {
                    rect x=(px(x)) y=(px(y)) width=(px(CELL)) height=(px(CELL)) fill="#eceff3" stroke="#ffffff" {}
                } @else {
                    @let p = win_probability(*wi, *wj);
                    @let (fill, ink) = p.map_or(("#eceff3".to_string(), MUTED), colour);
                    g {
                        title { "P(" (label) " beats " (other) ") = " (p.map_or("–".to_string(), |p| format!("{p:.3}"))) }
                        rect x=(px(x)) y=(px(y)) width=(px(CELL)) height=(px(CELL)) fill=(fill) stroke="#ffffff" {}
                        text x=(px(x + CELL / 2.0)) y=(px(y + CELL / 2.0 + 4.0)) font-size="11"
                            text-anchor="middle" fill=(ink) {
                            (p.map_or("–".to_string(), |p| format!("{p:.2}")))
                        }
                    }
                }
            }
        }
        @if cut > 0 {
            text x="12" y=(px(top + grid + 24.0)) font-size="11" fill=(MUTED) {
                "The first " (MAX_METHODS) " methods of the board; " (cut) " more not drawn."
            }
        }
    };
    Ok(Plot::new(format!("wins-{name}"), title, w, h, body))
}
