//! The board's plots as SVG, drawn on the server: global ranks with their bootstrap
//! intervals (`ranks`), each method's metric distribution per task and lab (`metrics`), the
//! Plackett-Luce win-probability matrix (`wins`) and each lab's local ranks against the
//! global ones (`agreement`). The page inlines them; `rb2 plot` writes them as files.
//!
//! Why hand-written with maud rather than a plotting crate: every label is a string from some
//! lab's signed records, and maud escapes every interpolated value by construction, as the
//! rest of the page is; four small chart types need only lines, rectangles and text; and the
//! bytes must be the same on every node (fixed-decimal coordinates, no fonts measured, no
//! clock), so two nodes serve identical pages for identical logs. ARCHITECTURE.md says more.
//!
//! Each plot is a pure function of the board, plus, for the distributions, the trials the
//! board's local rankings counted (`rb2_ranker::board::Samples`). The validity study's
//! charts (`study`: true vs board order, raw scores per lab) are drawn from its findings
//! (`rb2_store::validity::Validity`) with the same helpers.

mod agreement;
mod metrics;
mod ranks;
mod study;
mod wins;

#[cfg(test)]
mod tests;

use maud::{Markup, html};
use rb2_protocol::task::Task;
use rb2_ranker::board::{Board, Samples, ScopeBoard};

pub use wins::MAX_METHODS as MAX_WIN_METHODS;

/// One plot: its file stem (`ranks-overall`, `metrics-pouring`, …), its title, its size in
/// pixels and its drawing.
#[derive(Debug, Clone)]
pub struct Plot {
    pub name: String,
    pub title: String,
    pub width: f64,
    pub height: f64,
    body: Markup,
}

impl Plot {
    fn new(name: String, title: String, width: f64, height: f64, body: Markup) -> Plot {
        Plot {
            name,
            title,
            width: width.ceil(),
            height: height.ceil(),
            body,
        }
    }

    /// `NAME.svg`: the name is built from fixed words and task names only, never from a
    /// record's string, so it is always a plain file name.
    pub fn file_name(&self) -> String {
        format!("{}.svg", self.name)
    }

    /// The `<svg>` element for an HTML page (HTML puts it in the SVG namespace itself).
    pub fn inline(&self) -> Markup {
        self.svg(false)
    }

    /// A standalone SVG file: the XML declaration, the `<svg>` element with its namespace, a
    /// newline.
    pub fn file_bytes(&self) -> Vec<u8> {
        let mut out = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        out.push_str(&self.svg(true).0);
        out.push('\n');
        out.into_bytes()
    }

    /// The root: size, title (the accessible name, also drawn at the top left), a white
    /// background, then the drawing.
    fn svg(&self, standalone: bool) -> Markup {
        let (w, h) = (px(self.width), px(self.height));
        html! {
            svg xmlns=[standalone.then_some("http://www.w3.org/2000/svg")] class="plot"
                data-plot=(self.name) width=(w) height=(h) viewBox={ "0 0 " (w) " " (h) }
                role="img" font-family=(FONT) font-size="12" {
                title { (self.title) }
                rect width=(w) height=(h) fill="#ffffff" {}
                text x="12" y="22" font-size="14" font-weight="600" fill=(FG) { (self.title) }
                (self.body)
            }
        }
    }
}

/// The plots of a board, and the ones that could not be drawn with the reason.
#[derive(Debug, Clone, Default)]
pub struct PlotSet {
    pub plots: Vec<Plot>,
    /// (name, why), e.g. ("wins-zipping", "no global ranking on zipping").
    pub missing: Vec<(String, String)>,
}

impl PlotSet {
    fn add(&mut self, name: String, r: Result<Plot, String>) {
        match r {
            Ok(p) => self.plots.push(p),
            Err(why) => self.missing.push((name, why)),
        }
    }

    pub fn get(&self, name: &str) -> Option<&Plot> {
        self.plots.iter().find(|p| p.name == name)
    }
}

/// The file stems of one scope's plots (`overall` for the ranking over every task).
pub fn scope_name(scope: &ScopeBoard) -> &str {
    if scope.scope == rb2_ranker::board::OVERALL {
        "overall"
    } else {
        &scope.scope
    }
}

/// Every plot of `board` (of one task only, with `task`): for the overall scope `ranks-overall`
/// and `wins-overall`; per task `ranks-T`, `wins-T`, `metrics-T` and `agreement-T`. Without
/// `samples` the distributions show each method's mean and interval only.
pub fn plots(board: &Board, samples: Option<&Samples>, task: Option<Task>) -> PlotSet {
    let mut set = PlotSet::default();
    if task.is_none() {
        scope_plots(&mut set, &board.overall);
    }
    for t in board
        .tasks
        .iter()
        .filter(|t| task.is_none_or(|x| x == t.task))
    {
        scope_plots(&mut set, &t.board);
        let name = t.task.name();
        set.add(format!("metrics-{name}"), metrics::metrics(t, samples));
        set.add(format!("agreement-{name}"), agreement::agreement(t));
    }
    set
}

/// The validity study's plots of one design (`own`, `shared`: a fixed word, never a record's
/// string): per task `study-order-T-DESIGN` (true vs board order) and `study-scores-T-DESIGN`
/// (raw scores per lab and under the neutral profile).
pub fn study_plots(v: &rb2_store::validity::Validity, design: &'static str) -> PlotSet {
    let mut set = PlotSet::default();
    for t in &v.tasks {
        let name = t.task.name();
        set.add(
            format!("study-order-{name}-{design}"),
            study::order(t, design),
        );
        set.add(
            format!("study-scores-{name}-{design}"),
            study::scores(t, &v.labs, design),
        );
    }
    set
}

fn scope_plots(set: &mut PlotSet, scope: &ScopeBoard) {
    let name = scope_name(scope);
    set.add(format!("ranks-{name}"), ranks::ranks(scope));
    set.add(format!("wins-{name}"), wins::wins(scope));
}

// ---- shared drawing helpers -------------------------------------------------------------

const FONT: &str = "system-ui,-apple-system,'Segoe UI',Roboto,sans-serif";
/// Width of one character at 12 px, a generous estimate (no fonts are measured: the bytes
/// must not depend on the machine).
const CHAR_W: f64 = 7.0;
/// Longest label drawn in full; longer ones end in "…" (the whole label is the tooltip).
const LABEL_CHARS: usize = 32;
const FG: &str = "#1d232b";
const MUTED: &str = "#5b6673";
const LINE: &str = "#d9dee4";
/// One colour per lab (cycled): distinguishable, and readable on white.
const PALETTE: [&str; 8] = [
    "#4161a8", "#d9822b", "#1f7a4d", "#a83c3c", "#7b5ea7", "#2b9bb0", "#8c6d31", "#c2477f",
];

/// A coordinate with one decimal ("-0.0" is written "0.0").
fn px(v: f64) -> String {
    let v = if v == 0.0 || !v.is_finite() { 0.0 } else { v };
    format!("{v:.1}")
}

/// A record string as drawn: control characters (which XML cannot carry) replaced, and cut
/// to `max` characters with "…". Escaping is maud's.
fn clean(s: &str, max: usize) -> String {
    let mut out: String = s
        .chars()
        .map(|c| if c.is_control() { '\u{FFFD}' } else { c })
        .collect();
    if out.chars().count() > max {
        out = out.chars().take(max.saturating_sub(1)).collect();
        out.push('…');
    }
    out
}

fn text_width(s: &str) -> f64 {
    s.chars().count() as f64 * CHAR_W
}

/// Integer ticks from 1 to `n`: every one up to 15, then about 12 evenly, `n` always.
fn int_ticks(n: u32) -> Vec<u32> {
    let step = if n <= 15 { 1 } else { n.div_ceil(12) };
    let mut t: Vec<u32> = (1..=n).step_by(step as usize).collect();
    if t.last() != Some(&n) {
        t.push(n);
    }
    t
}

/// A horizontal axis at `y` from `x0` to `x1`, ticks at `ticks` (position, label), and a
/// title under it.
fn x_axis(y: f64, x0: f64, x1: f64, ticks: &[(f64, String)], title: &str) -> Markup {
    html! {
        g stroke=(MUTED) {
            line x1=(px(x0)) y1=(px(y)) x2=(px(x1)) y2=(px(y)) {}
            @for (x, _) in ticks {
                line x1=(px(*x)) y1=(px(y)) x2=(px(*x)) y2=(px(y + 4.0)) {}
            }
        }
        g fill=(MUTED) font-size="11" text-anchor="middle" {
            @for (x, label) in ticks {
                text x=(px(*x)) y=(px(y + 16.0)) { (label) }
            }
        }
        text x=(px((x0 + x1) / 2.0)) y=(px(y + 32.0)) fill=(MUTED) text-anchor="middle" { (title) }
    }
}
