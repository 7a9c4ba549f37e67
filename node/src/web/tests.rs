//! The router over a real loopback socket, and what the page and the text show.

use std::sync::Arc;

use rb2_protocol::body::{Body, EvalRun, MethodDescriptor, MethodRegister, Trial};
use rb2_protocol::ids::Digest;
use rb2_protocol::record::SignedRecord;
use rb2_protocol::sample::{SampleFederation, T0};
use rb2_protocol::task::{Split, Task};
use rb2_ranker::board::{Board, BoardDocument, BoardInput, derive};

use super::{BoardSource, render_html, render_text, router};

fn run(m: &MethodDescriptor, task: Task, n: usize, mean: u32) -> Body {
    let trials = (0..n)
        .map(|i| {
            let v = (i64::from(mean) + 20_000 * ((i % 5) as i64 - 2)).clamp(0, 1_000_000) as u32;
            Trial {
                object: (i / 5) as u16,
                position: (i % 5) as u16,
                split: Split::Test,
                metric_ppm: v,
                success: v >= 500_000,
            }
        })
        .collect();
    Body::EvalRun(EvalRun {
        task,
        protocol_version: task.protocol().version,
        method: m.id(),
        campaign: "campaign <1>".into(),
        setup_hash: Digest([1; 32]),
        params: Vec::new(),
        seed: 1,
        trials,
    })
}

/// Two labs of two orgs; lab A proposes a method with a hostile name that lab B confirms,
/// and a second method nobody else ran.
fn board() -> Board {
    derive(&input(1)).unwrap()
}

/// The records of `board()`, under a genesis of ranking version `version`.
pub(super) fn input(version: u16) -> BoardInput {
    let fed = SampleFederation::with_genesis(|g| g.ranking_version = version);
    let (mut a, ca) = fed.lab(10, "org-a");
    let (mut b, cb) = fed.lab(11, "org-b & co");
    let mut records: Vec<SignedRecord> = vec![ca, cb];
    let mut t = T0 + 10_000;
    let mut push = |author: &mut rb2_protocol::author::Author, body: Body| {
        t += 1000;
        records.push(author.append(body, t).unwrap());
    };
    let evil = rb2_protocol::sample::method("<script>alert(1)</script>").method;
    let lonely = rb2_protocol::sample::method("Lonely\"Net").method;
    push(
        &mut a,
        Body::MethodRegister(MethodRegister {
            method: evil.clone(),
        }),
    );
    push(
        &mut a,
        Body::MethodRegister(MethodRegister {
            method: lonely.clone(),
        }),
    );
    let means = [200_000, 300_000, 400_000, 500_000, 600_000];
    for author in [&mut a, &mut b] {
        for (d, v) in fed.genesis.baselines.iter().zip(means) {
            push(author, run(d, Task::Pouring, 60, v));
        }
        push(author, run(&evil, Task::Pouring, 60, 450_000));
    }
    push(&mut a, run(&lonely, Task::Pouring, 60, 350_000));
    BoardInput {
        federation: fed.federation,
        genesis: fed.genesis.clone(),
        records,
        equivocators: Vec::new(),
        cut: Vec::new(),
    }
}

struct Fixed(Arc<Board>);

impl BoardSource for Fixed {
    fn board(&self) -> Option<Arc<Board>> {
        Some(self.0.clone())
    }
}

/// GET through ureq on the blocking pool: (status code, headers as `name: value` lines, body).
async fn get(addr: std::net::SocketAddr, path: &str) -> (u16, String, Vec<u8>) {
    let url = format!("http://{addr}{path}");
    tokio::task::spawn_blocking(move || {
        let agent: ureq::Agent = ureq::Agent::config_builder()
            .http_status_as_error(false)
            .build()
            .into();
        let mut resp = agent.get(&url).call().unwrap();
        let headers: String = resp
            .headers()
            .iter()
            .map(|(k, v)| format!("{}: {}\n", k, v.to_str().unwrap_or("")))
            .collect();
        let body = resp.body_mut().read_to_vec().unwrap();
        (resp.status().as_u16(), headers.to_ascii_lowercase(), body)
    })
    .await
    .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serves_the_board_json_with_its_digest_and_the_page() {
    let board = Arc::new(board());
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let app = router(Arc::new(Fixed(board.clone())));
    let server = tokio::spawn(async move { axum::serve(listener, app).await });

    let (status, headers, body) = get(addr, "/api/board").await;
    assert_eq!(status, 200);
    assert!(
        headers.contains("content-type: application/json"),
        "{headers}"
    );
    let doc: BoardDocument = serde_json::from_slice(&body).unwrap();
    assert_eq!(doc.digest, board.digest());
    assert_eq!(doc.board.canonical_bytes(), board.canonical_bytes());
    // The board inside the document is the canonical bytes verbatim.
    let text = String::from_utf8(body).unwrap();
    let inner = text
        .strip_prefix(&format!("{{\"digest\":\"{}\",\"board\":", board.digest()))
        .and_then(|r| r.strip_suffix('}'))
        .unwrap();
    assert_eq!(inner.as_bytes(), board.canonical_bytes().as_slice());

    let (status, headers, body) = get(addr, "/").await;
    assert_eq!(status, 200);
    assert!(headers.contains("content-type: text/html"), "{headers}");
    let page = String::from_utf8(body).unwrap();
    assert!(page.contains(&board.digest()));

    let (status, _, _) = get(addr, "/nope").await;
    assert_eq!(status, 404);
    server.abort();
}

#[test]
fn the_page_escapes_record_strings_and_shows_states_and_reasons() {
    let board = board();
    let page = render_html(&board);
    assert!(!page.contains("<script>"), "a method name became markup");
    assert!(page.contains("&lt;script&gt;alert(1)&lt;/script&gt;"));
    assert!(page.contains("Lonely&quot;Net"));
    assert!(page.contains("org-b &amp; co"));
    assert!(page.contains("campaign &lt;1&gt;"));
    assert!(page.contains("no lab of another org has run it on pouring"));
    assert!(page.contains("verified, awaiting second lab") || page.contains(">verified<"));
    assert!(page.contains("Suggested baselines"));
    assert!(page.contains(&board.cut.digest));
    // The plots are inline, under their scopes.
    for name in [
        "ranks-overall",
        "wins-overall",
        "ranks-pouring",
        "wins-pouring",
        "metrics-pouring",
        "agreement-pouring",
    ] {
        assert!(
            page.contains(&format!(
                "<figure id=\"plot-{name}\"><svg class=\"plot\" data-plot=\"{name}\""
            )),
            "{name}"
        );
    }
    // Self-contained: no external assets, no scripts.
    assert!(!page.contains("http://") && !page.contains("https://"));
    assert!(!page.contains("<script"));
}

#[test]
fn the_text_lists_every_task_method_and_lab() {
    let board = board();
    let text = render_text(&board);
    assert!(text.contains(&format!("board digest {}", board.digest())));
    assert!(text.contains("== pouring"));
    assert!(text.contains("== overall =="));
    assert!(text.contains("MOReL"));
    assert!(text.contains("Lonely\"Net"));
    assert!(text.contains("no lab of another org has run it on pouring"));
    assert!(text.contains("suggested baselines:"));
    assert!(text.contains("lab-10"));
    assert!(text.contains("org-b & co"));
    // Columns line up: every row of the pouring ranking has the same prefix width.
    let ranked: Vec<&str> = text
        .lines()
        .skip_while(|l| !l.starts_with("== pouring"))
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .collect();
    assert!(ranked.len() >= 7, "{ranked:?}");
    let col = ranked[0].find("method").unwrap();
    assert!(ranked[2..].iter().all(|l| l.len() > col));
}

/// A board source with the node's refits in a given state.
struct WithInfluence(Arc<Board>, crate::influence::InfluenceState);

impl BoardSource for WithInfluence {
    fn board(&self) -> Option<Arc<Board>> {
        Some(self.0.clone())
    }
    fn influence(&self) -> crate::influence::InfluenceState {
        self.1.clone()
    }
}

/// The leave-one-lab-out refits of `input(1)`, as the node's task makes them.
fn report(full: &Board) -> crate::influence::InfluenceReport {
    let base = input(1);
    let mut cache = rb2_ranker::board::LocalCache::default();
    let refits = rb2_store::influence::units(&base.records, full)
        .into_iter()
        .map(|unit| {
            let kept = BoardInput {
                records: rb2_store::influence::kept(&base.records, &unit),
                ..input(1)
            };
            rb2_store::influence::refit(&kept, full, unit, &mut cache)
        })
        .collect::<Vec<_>>();
    crate::influence::InfluenceReport {
        digest: full.digest(),
        total: refits.len(),
        not_refitted: 0,
        refits,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_and_the_api_show_the_refits_of_the_board_served_and_no_others() {
    use crate::influence::InfluenceState;
    let board = Arc::new(board());
    let full = report(&board);
    // Without lab B, the hostile-named method lab A proposed loses its second lab.
    assert!(
        full.refits.iter().any(|r| !r.changes.is_empty()),
        "{full:?}"
    );
    let stale = crate::influence::InfluenceReport {
        digest: "another board".into(),
        ..full.clone()
    };
    let cases = [
        (InfluenceState::Off, 404, None),
        (InfluenceState::Waiting, 503, Some("have not begun yet")),
        (
            InfluenceState::Report(Arc::new(stale)),
            503,
            Some("have not begun yet"),
        ),
        (
            InfluenceState::Report(Arc::new(full.clone())),
            200,
            Some("Without lab"),
        ),
    ];
    for (state, code, shown) in cases {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let app = router(Arc::new(WithInfluence(board.clone(), state)));
        let server = tokio::spawn(async move { axum::serve(listener, app).await });
        let (status, headers, body) = get(addr, "/api/influence").await;
        assert_eq!(status, code, "{}", String::from_utf8_lossy(&body));
        assert!(headers.contains("application/json"), "{headers}");
        let v: serde_json::Value = serde_json::from_slice(&body).unwrap();
        if code == 200 {
            assert_eq!(v["digest"], board.digest());
            assert_eq!(v["complete"], true);
            assert_eq!(
                v["refits"],
                serde_json::to_value(&full.refits).unwrap(),
                "the API serves the refits as `rb2 influence --json` prints them"
            );
        } else {
            assert!(v["error"].is_string(), "{v}");
        }
        let (_, _, page) = get(addr, "/").await;
        let page = String::from_utf8(page).unwrap();
        match shown {
            None => assert!(!page.contains("What the ranking hangs on")),
            Some(text) => {
                assert!(page.contains("What the ranking hangs on"));
                assert!(page.contains(text), "{text}");
            }
        }
        if code == 200 {
            // The refit names what moves, escaped like every record string.
            assert!(page.contains("&lt;script&gt;alert(1)&lt;/script&gt;"));
            assert!(!page.contains("<script>"));
            assert!(page.contains(&format!("{} refits: ", full.refits.len())));
        }
        server.abort();
    }
}
