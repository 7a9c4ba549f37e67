//! The ranker-at-the-limit benchmark: the 1,000-item / 200,000-ranking Plackett-Luce fit with
//! ties (with covariance and standard errors) and the 100-item / 5,000-ranking fixture (with
//! SEs and quasi-SEs), timed for the current code (ranking version 2) and for the previous
//! code (`rb2_ranker::v1::plackett_luce`, ranking version 1, kept verbatim) in the same run,
//! alternating, so the ratio is fair on a loaded machine.
//! Also checks that the fit is bit-identical for 1, 2 and 3 threads.
//!
//! Run: `cargo bench -p rb2-ranker --bench pl_limit`. With `PL_LIMIT_WRITE=<dir>` it only
//! writes the generated inputs in the `rb2 stats plackett-luce` format (with ties and the
//! no-ties twin) for the CLI and choix comparisons; with `PL_LIMIT_DIGEST=1` it also prints each
//! case's fit digest (BLAKE3 of the fit's JSON), to check that a change keeps every bit.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types,
    clippy::print_stdout
)] // benches may panic on a broken fixture, read and write their files and print

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rb2_ranker::plackett_luce::{PlInput, PlOptions, Rankings, SolverOptions, fit};
use rb2_ranker::v1::plackett_luce as baseline;
use std::time::Instant;

/// The anchors' recipe (see `plackett_luce.rs`): log-worth ~ N(0,1), 3-6 items, Gumbel order,
/// adjacent ties with probability 0.25 up to 3 items (`ties = false`: none, the "no-ties twin").
fn generate(n_items: usize, n_rankings: usize, seed: u64, ties: bool) -> PlInput {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let theta: Vec<f64> = (0..n_items)
        .map(|_| {
            let (u1, u2): (f64, f64) = (rng.r#gen::<f64>().max(1e-300), rng.r#gen());
            (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        })
        .collect();
    let items: Vec<String> = (0..n_items).map(|i| format!("I{i:04}")).collect();
    let mut rankings = Vec::with_capacity(n_rankings);
    let mut chosen: Vec<usize> = Vec::new();
    for _ in 0..n_rankings {
        let size = rng.gen_range(3..=6);
        chosen.clear();
        while chosen.len() < size {
            let i = rng.gen_range(0..n_items);
            if !chosen.contains(&i) {
                chosen.push(i);
            }
        }
        let mut scored: Vec<(f64, usize)> = chosen
            .iter()
            .map(|&i| {
                let u: f64 = rng.r#gen::<f64>().max(1e-300);
                (theta[i] - (-u.ln()).ln(), i)
            })
            .collect();
        scored.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut groups: Vec<Vec<String>> = Vec::new();
        for (k, &(_, i)) in scored.iter().enumerate() {
            let merge = k > 0 && groups.last().is_some_and(|g| g.len() < 3) && rng.gen_bool(0.25);
            if merge && ties {
                groups.last_mut().unwrap().push(items[i].clone());
            } else {
                groups.push(vec![items[i].clone()]);
            }
        }
        rankings.push(groups);
    }
    PlInput {
        items,
        rankings,
        weights: None,
    }
}

fn fixture_100() -> PlInput {
    let path = format!(
        "{}/tests/fixtures/pl_syn_100items_5000.json",
        env!("CARGO_MANIFEST_DIR")
    );
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn opts(vcov: bool, quasi: bool, threads: usize) -> PlOptions {
    PlOptions {
        vcov,
        quasi,
        solver: SolverOptions {
            threads,
            ..SolverOptions::default()
        },
        ..PlOptions::default()
    }
}

fn old_opts(vcov: bool, quasi: bool) -> PlOptions {
    PlOptions {
        vcov,
        quasi,
        ..PlOptions::default()
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// CPU seconds used by this process so far, all threads (utime + stime from /proc, 10 ms
/// ticks): on a shared machine, work done rather than time waited.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

/// Wall and CPU seconds of one call.
fn timed(f: &mut impl FnMut()) -> (f64, f64) {
    let (t, c) = (Instant::now(), cpu_seconds());
    f();
    (t.elapsed().as_secs_f64(), cpu_seconds() - c)
}

/// Time `new` and `old` alternately, `reps` times each; medians of (wall, CPU) seconds.
fn race(reps: usize, mut new: impl FnMut(), mut old: impl FnMut()) -> ((f64, f64), (f64, f64)) {
    let (mut tn, mut to, mut cn, mut co) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..reps {
        let (w, c) = timed(&mut new);
        tn.push(w);
        cn.push(c);
        let (w, c) = timed(&mut old);
        to.push(w);
        co.push(c);
    }
    ((median(tn), median(cn)), (median(to), median(co)))
}

fn case(name: &str, input: &PlInput, vcov: bool, quasi: bool, reps: usize) {
    // `PL_LIMIT_ONLY=<text>`: only the cases whose name contains it.
    if let Ok(only) = std::env::var("PL_LIMIT_ONLY")
        && !name.contains(&only)
    {
        return;
    }
    let set = Rankings::from_input(input).unwrap();
    let new_fit = fit(&set, &opts(vcov, quasi, 0)).unwrap();
    let old_fit = baseline::fit(&set, &old_opts(vcov, quasi)).unwrap();
    let max_dev = new_fit
        .log_worth_ref_first
        .values()
        .zip(old_fit.log_worth_ref_first.values())
        .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
    let se_dev = match (
        &new_fit.log_worth_ref_first_se,
        &old_fit.log_worth_ref_first_se,
    ) {
        (Some(a), Some(b)) => a
            .values()
            .zip(b.values())
            .fold(0.0f64, |m, (x, y)| m.max((x / y - 1.0).abs())),
        _ => f64::NAN,
    };
    // `PL_LIMIT_DIGEST=1`: the fit's digest (BLAKE3 of its JSON), to check that a change
    // leaves every bit of the fit as it was.
    if std::env::var_os("PL_LIMIT_DIGEST").is_some() {
        let json = serde_json::to_vec(&new_fit).unwrap();
        println!("fit digest {name}: {}", blake3::hash(&json).to_hex());
    }
    // Bit-identity across thread counts.
    for threads in [1, 2, 3] {
        let f = fit(&set, &opts(vcov, quasi, threads)).unwrap();
        assert_eq!(f, new_fit, "{name}: threads = {threads} changed the fit");
    }
    let ((tn, cn), (to, co)) = race(
        reps,
        || {
            std::hint::black_box(fit(&set, &opts(vcov, quasi, 0)).unwrap());
        },
        || {
            std::hint::black_box(baseline::fit(&set, &old_opts(vcov, quasi)).unwrap());
        },
    );
    let ((t1, c1), _) = race(
        reps.min(3),
        || {
            std::hint::black_box(fit(&set, &opts(vcov, quasi, 1)).unwrap());
        },
        || {},
    );
    println!(
        "| {name} | {:.1} ms ({:.2} s CPU) | {:.1} ms ({:.2} s CPU) | {:.1} ms ({:.2} s CPU) | {:.2}x wall, {:.2}x CPU (1 thread) | {} / {} | {:.1e} | {:.1e} |",
        tn * 1e3,
        cn,
        t1 * 1e3,
        c1,
        to * 1e3,
        co,
        to / tn,
        co / c1,
        new_fit.iterations,
        old_fit.iterations,
        max_dev,
        se_dev,
    );
}

/// Peak resident set size of this process so far (VmHWM), in MB.
fn peak_rss_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// What `rb2 stats plackett-luce [--no-vcov]` does, in one process, by the new route (streaming
/// reader, compact rankings) or the old one (JSON tree of strings, previous fit code): read,
/// parse, fit, print. Prints times, iterations and the peak RSS (run each route in its own
/// process: the peak is per process).
fn cli_route(path: &str, route: &str, vcov: bool) {
    let t0 = Instant::now();
    let bytes = std::fs::read(path).unwrap();
    let (parse_s, fit_s, iterations, out) = if route == "new" {
        let set: Rankings = serde_json::from_slice(&bytes).unwrap();
        drop(bytes);
        let parse_s = t0.elapsed().as_secs_f64();
        let f = fit(&set, &opts(vcov, vcov, 0)).unwrap();
        let fit_s = t0.elapsed().as_secs_f64() - parse_s;
        let out =
            serde_json::to_string(&(&f.log_worth_ref_first, &f.log_worth_ref_first_se)).unwrap();
        (parse_s, fit_s, f.iterations, out)
    } else {
        let input: PlInput = serde_json::from_slice(&bytes).unwrap();
        drop(bytes);
        let parse_s = t0.elapsed().as_secs_f64();
        let o = old_opts(vcov, vcov);
        let f = baseline::fit_input(&input, &o).unwrap();
        let fit_s = t0.elapsed().as_secs_f64() - parse_s;
        let out =
            serde_json::to_string(&(&f.log_worth_ref_first, &f.log_worth_ref_first_se)).unwrap();
        (parse_s, fit_s, f.iterations, out)
    };
    println!(
        "route {route} vcov {vcov}: parse {:.3} s, fit {:.3} s, total {:.3} s, {iterations} iterations, peak RSS {:.0} MB, {} output bytes",
        parse_s,
        fit_s,
        t0.elapsed().as_secs_f64(),
        peak_rss_mb(),
        out.len()
    );
}

fn main() {
    if let Ok(path) = std::env::var("PL_LIMIT_CLI") {
        let route = std::env::var("PL_LIMIT_ROUTE").unwrap_or_else(|_| "new".into());
        let vcov = std::env::var("PL_LIMIT_NO_VCOV").is_err();
        cli_route(&path, &route, vcov);
        return;
    }
    if let Ok(dir) = std::env::var("PL_LIMIT_WRITE") {
        for (file, ties) in [
            ("pl_1000x200000_ties.json", true),
            ("pl_1000x200000_noties.json", false),
        ] {
            let input = generate(1000, 200_000, 20214, ties);
            let path = format!("{dir}/{file}");
            std::fs::write(&path, serde_json::to_vec(&input).unwrap()).unwrap();
            println!("wrote {path}");
        }
        return;
    }
    println!(
        "threads available: {}",
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    println!(
        "| case | new (all threads) | new (1 thread) | previous code | speed-up | iterations new / old | max |Δ log-worth| | max rel Δ SE |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
    let fx = fixture_100();
    case(
        "100 items / 5,000, fit + SEs + quasi-SEs",
        &fx,
        true,
        true,
        11,
    );
    case("100 items / 5,000, fit only", &fx, false, false, 11);
    let big = generate(1000, 200_000, 20214, true);
    case(
        "1,000 items / 200,000 with ties, fit + vcov + SEs",
        &big,
        true,
        false,
        3,
    );
    case(
        "1,000 items / 200,000 with ties, fit only",
        &big,
        false,
        false,
        3,
    );
    let twin = generate(1000, 200_000, 20214, false);
    case(
        "1,000 items / 200,000 no ties, fit + vcov + SEs",
        &twin,
        true,
        false,
        3,
    );
}
