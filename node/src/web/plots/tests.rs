//! The plots are well-formed SVG of the size they declare, record strings are escaped in
//! them, their numbers are the board's, and the same board gives the same bytes.

use rb2_ranker::board::{LocalCache, derive_with_samples};

use super::metrics::{BINS, histogram};
use super::wins::win_probability;
use super::{PlotSet, plots};
use crate::web::tests::input;

fn plot_set(version: u16) -> (rb2_ranker::board::Board, PlotSet) {
    let (board, samples) =
        derive_with_samples(&input(version), &mut LocalCache::default()).unwrap();
    let set = plots(&board, Some(&samples), None);
    (board, set)
}

/// Parses `bytes` as XML and returns the root `<svg>`'s (width, height) after checking its
/// namespace and that the viewBox is "0 0 width height".
fn parse(bytes: &[u8]) -> (f64, f64, String) {
    let text = std::str::from_utf8(bytes).unwrap().to_owned();
    let doc = roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("not XML: {e}\n{text}"));
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg");
    assert_eq!(
        root.tag_name().namespace(),
        Some("http://www.w3.org/2000/svg")
    );
    let w: f64 = root.attribute("width").unwrap().parse().unwrap();
    let h: f64 = root.attribute("height").unwrap().parse().unwrap();
    assert!(w >= 200.0 && h >= 100.0, "{w} x {h}");
    assert_eq!(
        root.attribute("viewBox"),
        Some(format!("0 0 {w:.1} {h:.1}").as_str())
    );
    assert!(
        root.children()
            .any(|c| c.has_tag_name(("http://www.w3.org/2000/svg", "title")))
    );
    // Everything drawn lies inside the declared size.
    for n in root.descendants().filter(|n| n.is_element()) {
        for (a, limit) in [
            ("x", w),
            ("x1", w),
            ("x2", w),
            ("cx", w),
            ("y", h),
            ("y1", h),
            ("y2", h),
            ("cy", h),
        ] {
            if let Some(v) = n.attribute(a) {
                let v: f64 = v.parse().unwrap();
                assert!(
                    (0.0..=limit).contains(&v),
                    "{a}={v} outside 0..{limit} in {:?}",
                    n.tag_name()
                );
            }
        }
    }
    (w, h, text)
}

#[test]
fn every_plot_is_well_formed_svg_of_its_declared_size() {
    let (board, set) = plot_set(3);
    let names: Vec<&str> = set.plots.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "ranks-overall",
            "wins-overall",
            "ranks-pouring",
            "wins-pouring",
            "metrics-pouring",
            "agreement-pouring"
        ],
        "missing: {:?}",
        set.missing
    );
    assert!(set.missing.is_empty());
    for p in &set.plots {
        let (w, h, text) = parse(&p.file_bytes());
        assert_eq!((w, h), (p.width, p.height), "{}", p.name);
        assert!(text.contains(&format!("data-plot=\"{}\"", p.name)));
        // The inline form is the same element without the namespace (HTML adds it).
        let inline = p.inline().into_string();
        assert!(!inline.contains("xmlns"));
        assert_eq!(
            text.replace(" xmlns=\"http://www.w3.org/2000/svg\"", ""),
            format!("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n{inline}\n")
        );
    }
    // Every ranked method has a row in the ranks plot.
    let ranks = &set.get("ranks-pouring").unwrap().inline().into_string();
    for e in &board
        .task(rb2_protocol::task::Task::Pouring)
        .unwrap()
        .board
        .ranking
        .as_ref()
        .unwrap()
        .entries
    {
        assert!(ranks.contains(&format!("rank {} ", e.statistical_rank)));
    }
}

#[test]
fn hostile_names_are_escaped_inside_the_svg() {
    let (_, set) = plot_set(3);
    let mut seen = 0;
    for p in &set.plots {
        let text = String::from_utf8(p.file_bytes()).unwrap();
        assert!(
            !text.contains("<script"),
            "{}: a method name became markup",
            p.name
        );
        assert!(!text.contains("Lonely\"Net"), "{}", p.name);
        if text.contains("&lt;script&gt;alert(1)&lt;/script&gt;") {
            seen += 1;
        }
        // The parsed text is the name as signed.
        let doc = roxmltree::Document::parse(&text).unwrap();
        if doc
            .descendants()
            .any(|n| n.text() == Some("<script>alert(1)</script>"))
        {
            seen += 1;
        }
    }
    assert_eq!(
        seen,
        2 * set.plots.len(),
        "the hostile method is drawn, as text, in every plot"
    );
    let metrics = String::from_utf8(set.get("metrics-pouring").unwrap().file_bytes()).unwrap();
    assert!(metrics.contains("campaign &lt;1&gt;"));
    assert!(metrics.contains("Lonely&quot;Net (pending)"));
}

#[test]
fn the_same_board_gives_the_same_bytes() {
    let (_, a) = plot_set(3);
    let (_, b) = plot_set(3);
    assert_eq!(a.plots.len(), b.plots.len());
    for (x, y) in a.plots.iter().zip(&b.plots) {
        assert_eq!(x.file_bytes(), y.file_bytes(), "{}", x.name);
    }
}

#[test]
fn positions_are_drawn_from_ranking_version_3_only() {
    let (_, v3) = plot_set(3);
    let (_, v1) = plot_set(1);
    let r3 = v3.get("ranks-pouring").unwrap().inline().into_string();
    let r1 = v1.get("ranks-pouring").unwrap().inline().into_string();
    assert!(r3.contains("position by worth"), "{r3}");
    assert!(r3.contains(" · position "));
    assert!(!r1.contains("position"), "{r1}");
}

#[test]
fn win_probabilities_are_worth_ratios_and_complementary() {
    let (board, set) = plot_set(3);
    let entries = &board.overall.ranking.as_ref().unwrap().entries;
    let (a, b) = (entries[0].worth.unwrap(), entries[1].worth.unwrap());
    let p = win_probability(a, b).unwrap();
    assert_eq!(p, a / (a + b));
    assert!((p + win_probability(b, a).unwrap() - 1.0).abs() < 1e-15);
    assert_eq!(win_probability(0.0, 0.0), None);
    // The cell of the first row and second column shows it, to two decimals.
    let svg = set.get("wins-overall").unwrap().inline().into_string();
    assert!(svg.contains(&format!(") = {p:.3}</title>")), "{svg}");
    assert!(svg.contains(&format!(">{p:.2}</text>")));
}

#[test]
fn histograms_count_every_trial_once_with_one_in_the_last_bin() {
    let h = histogram(&[0.0, 0.049, 0.05, 0.5, 0.999, 1.0, 1.0]);
    assert_eq!(h.len(), BINS);
    assert_eq!(h[0], 2);
    assert_eq!(h[1], 1);
    assert_eq!(h[10], 1);
    assert_eq!(h[BINS - 1], 3);
    assert_eq!(h.iter().sum::<u32>(), 7);
}

#[test]
fn without_a_ranking_the_plots_say_why() {
    let (board, samples) = derive_with_samples(&input(3), &mut LocalCache::default()).unwrap();
    let mut board = board;
    board.tasks[0].board.ranking = None;
    board.overall.ranking = None;
    let set = plots(
        &board,
        Some(&samples),
        Some(rb2_protocol::task::Task::Pouring),
    );
    let names: Vec<&str> = set.plots.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["metrics-pouring"]);
    let missing: Vec<&str> = set.missing.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        missing,
        ["ranks-pouring", "wins-pouring", "agreement-pouring"]
    );
    assert!(
        set.missing
            .iter()
            .all(|(_, why)| why == "no global ranking on pouring")
    );
    // Without the trials, the distributions still show means and intervals.
    let set = plots(&board, None, Some(rb2_protocol::task::Task::Pouring));
    let m = set.get("metrics-pouring").unwrap().inline().into_string();
    assert!(m.contains("trials not at hand"));
    assert!(!m.contains("fill-opacity=\"0.55\""));
}

/// A study's findings with a known shape: four methods, the board ties the top two and
/// reverses the last pair, three labs.
fn study() -> rb2_store::validity::Validity {
    use rb2_store::validity::{LabScore, MethodRow, TaskValidity, Tau, Validity};
    let labs = ["lab-a", "lab-b", "lab-<c>"];
    let rows = [
        ("best", 0.9, Some(0.7)),
        ("good", 0.6, Some(0.7)),
        ("fair\"<x>", 0.3, Some(-0.9)),
        ("poor", 0.1, Some(-0.5)),
        ("unranked", 0.05, None),
    ];
    let methods = rows
        .iter()
        .map(|(m, mean, worth)| MethodRow {
            method: (*m).into(),
            label: worth.map(|_| (*m).into()),
            neutral_trials: 30,
            neutral_mean: *mean,
            neutral_ci: (mean - 0.1, mean + 0.1),
            neutral_rank: 1,
            labs: labs
                .iter()
                .enumerate()
                .map(|(k, l)| LabScore {
                    lab: (*l).into(),
                    trials: 8,
                    mean: mean * (1.0 - 0.25 * k as f64),
                    change_vs_neutral: Some(-0.25 * k as f64),
                })
                .collect(),
            lab_spread: Some(0.5),
            lab_range: (mean * 0.5, *mean),
            board_rank: worth.map(|_| 1),
            board_position: None,
            board_log_worth: *worth,
        })
        .collect();
    let tau = |v| Tau {
        value: Some(v),
        undefined: None,
        n: 4,
        x: Vec::new(),
        y: Vec::new(),
    };
    Validity {
        board_digest: "d".into(),
        labs: labs.iter().map(|l| (*l).to_string()).collect(),
        tasks: vec![TaskValidity {
            task: rb2_protocol::task::Task::Pouring,
            methods,
            tau_board_worth: tau(0.55),
            tau_board_rank: tau(0.0),
            tau_labs: labs.iter().map(|l| ((*l).to_string(), tau(1.0))).collect(),
            scoring_methods: 4,
            shifted_methods: 4,
            max_spread: Some(0.5),
            labs_needed: None,
            labs_needed_error: Some("none".into()),
            not_ranked: vec![("unranked".into(), "pending".into())],
        }],
    }
}

#[test]
fn the_study_plots_are_well_formed_and_cross_only_where_the_orders_disagree() {
    let set = super::study_plots(&study(), "own");
    let names: Vec<&str> = set.plots.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        names,
        ["study-order-pouring-own", "study-scores-pouring-own"]
    );
    for p in &set.plots {
        let (w, h, text) = parse(&p.file_bytes());
        assert_eq!((w, h), (p.width, p.height), "{}", p.name);
        assert!(
            !text.contains("<x>") && text.contains("&lt;x&gt;"),
            "{}",
            p.name
        );
        assert!(text.contains("lab-&lt;c&gt;") || p.name == "study-order-pouring-own");
    }
    // The order chart: one line per ranked method (not the unranked one), its τ in the title.
    let order = set
        .get("study-order-pouring-own")
        .unwrap()
        .inline()
        .into_string();
    assert!(
        order.contains("pouring · own · Kendall τ-b 0.55"),
        "{order}"
    );
    assert!(!order.contains("unranked"));
    let doc_text =
        String::from_utf8(set.get("study-order-pouring-own").unwrap().file_bytes()).unwrap();
    let doc = roxmltree::Document::parse(&doc_text).unwrap();
    let lines: Vec<(f64, f64)> = doc
        .descendants()
        .filter(|n| n.has_tag_name("line") && n.attribute("stroke-width") == Some("2"))
        .map(|n| {
            let v = |a| n.attribute(a).unwrap().parse::<f64>().unwrap();
            (v("y1"), v("y2"))
        })
        .collect();
    assert_eq!(lines.len(), 4);
    let crossings = (0..4)
        .flat_map(|i| (i + 1..4).map(move |j| (i, j)))
        .filter(|&(i, j)| (lines[i].0 - lines[j].0) * (lines[i].1 - lines[j].1) < 0.0)
        .count();
    // Only fair/poor are reversed; best/good are tied on the board and do not cross.
    assert_eq!(crossings, 1, "{lines:?}");
    // One tie band on the board side.
    assert_eq!(
        doc.descendants()
            .filter(|n| n.has_tag_name("rect") && n.attribute("rx") == Some("8"))
            .count(),
        1
    );
    // The scores chart: every method, a dot per lab, the spread written.
    let scores = set
        .get("study-scores-pouring-own")
        .unwrap()
        .inline()
        .into_string();
    assert!(scores.contains("unranked") && scores.contains("50 %"));
    assert_eq!(scores.matches("r=\"4.5\"").count(), 5 * 3);
}
