//! The board's plots (issue #16 item 3): the leaderboard page of a live node, loaded in a
//! headless Chromium over the DevTools protocol, has every plot as an SVG of its declared
//! size and logs no console error (a campaign named like an HTML injection included); and
//! `rb2 plot` on an export of the same log writes the same drawings as files.
//!
//! Where no Chromium is installed the browser test is compiled as ignored, so the runner
//! reports it as skipped with the reason (`tests/build.rs`); `scripts/setup.sh` installs it.

use std::io::ErrorKind;
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use rb2_node::daemon::NodeHandle;
use rb2_protocol::task::Task;
use rb2_store::lab::LabDir;
use rb2_tests::{digest, eventually, federation, record_count, results, start, submission};
use serde_json::{Value, json};

const BIN: &str = env!("CARGO_BIN_EXE_rb2-under-test");

/// A campaign name that would run script and fetch an image if the page did not escape it.
const HOSTILE: &str = "c1 <img src=x onerror=\"console.error('injected')\">";

/// The plots a pouring-only board has.
const PLOTS: [&str; 6] = [
    "ranks-overall",
    "wins-overall",
    "ranks-pouring",
    "wins-pouring",
    "metrics-pouring",
    "agreement-pouring",
];

/// Two labs, each running four baselines on pouring in a campaign with a hostile name; both
/// nodes hold every record and agree on the board.
async fn two_labs(dir: &Path) -> (Vec<LabDir>, Vec<NodeHandle>) {
    let labs = federation(dir, 2, 300);
    let mut nodes = Vec::new();
    for l in &labs {
        nodes.push(start(l).await);
    }
    let mut signed = 2;
    for (i, node) in nodes.iter().enumerate() {
        for (k, (method, skill)) in [
            ("BC-Open", 0.7),
            ("NDP", 0.5),
            ("BC-Closed", 0.45),
            ("MOReL", 0.2),
        ]
        .into_iter()
        .enumerate()
        {
            let r = results(Task::Pouring, method, skill, (10 * i + k) as u64, HOSTILE);
            signed += node.author(submission(node, &r)).await.unwrap().len() as u64;
        }
    }
    // Every record is in, and both boards are derived from all eight runs and agree.
    let runs = |n: &NodeHandle| {
        let b = n.shared.board.read().unwrap().board.clone();
        b.map_or(0, |b| b.counts.eval_runs)
    };
    assert!(
        eventually(Duration::from_secs(30), || nodes.iter().all(
            |n| record_count(n) == signed && runs(n) == 8 && digest(n) == digest(&nodes[0])
        ))
        .await,
        "the nodes did not converge"
    );
    (labs, nodes)
}

/// The browser the story runs (the lookup of `tests/build.rs`).
fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("RB2_CHROMIUM") {
        return Some(PathBuf::from(p)).filter(|p| p.is_file());
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|d| ["chromium", "chromium-browser"].map(|n| d.join(n)))
        .find(|p| p.is_file())
}

/// A headless Chromium with the DevTools protocol on a free loopback port, its own fresh
/// profile, and nothing that reaches out on its own.
struct Browser {
    child: Child,
    port: u16,
    browser_path: String,
    _profile: tempfile::TempDir,
}

impl Browser {
    fn launch(exe: &Path) -> Browser {
        let profile = tempfile::tempdir().unwrap();
        let mut child = Command::new(exe)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--disable-dev-shm-usage",
                "--remote-debugging-address=127.0.0.1",
                "--remote-debugging-port=0",
                "--window-size=1400,1000",
            ])
            .arg(format!("--user-data-dir={}", profile.path().display()))
            .arg("about:blank")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("{} does not start: {e}", exe.display()));
        // Chromium writes the port it bound, and the browser's DevTools path, to this file.
        let file = profile.path().join("DevToolsActivePort");
        let end = Instant::now() + Duration::from_secs(30);
        let (port, browser_path) = loop {
            if let Ok(s) = std::fs::read_to_string(&file)
                && let Some((port, path)) = s.trim().split_once('\n')
                && let Ok(port) = port.trim().parse::<u16>()
            {
                break (port, path.trim().to_owned());
            }
            if Instant::now() > end {
                let _ = child.kill();
                let _ = child.wait();
                panic!("Chromium wrote no DevToolsActivePort in 30 s");
            }
            std::thread::sleep(Duration::from_millis(50));
        };
        Browser {
            child,
            port,
            browser_path,
            _profile: profile,
        }
    }

    fn browser_url(&self) -> String {
        format!("ws://127.0.0.1:{}{}", self.port, self.browser_path)
    }

    /// A DevTools session on a new blank page (opened through the browser's session; a
    /// page's own endpoint is `/devtools/page/<target id>`).
    fn page(&self) -> Cdp {
        let url = self.browser_url();
        let mut b = Cdp::connect(self.port, &url)
            .unwrap_or_else(|e| panic!("DevTools session on {url}: {e}"));
        let target = b.send("Target.createTarget", json!({"url": "about:blank"}));
        let id = target["targetId"].as_str().expect("a target id");
        let page = format!("ws://127.0.0.1:{}/devtools/page/{id}", self.port);
        Cdp::connect(self.port, &page).unwrap_or_else(|e| panic!("DevTools session on {page}: {e}"))
    }
}

/// The browser ends with the test, passed or not: asked to close (which ends its helper
/// processes too), killed if it has not within 10 s (a killed browser's helpers exit as well).
impl Drop for Browser {
    fn drop(&mut self) {
        if let Ok(mut b) = Cdp::connect(self.port, &self.browser_url()) {
            let msg = json!({"id": 1, "method": "Browser.close"}).to_string();
            let _ = b.ws.send(tungstenite::Message::text(msg));
        }
        let end = Instant::now() + Duration::from_secs(10);
        while Instant::now() < end {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One DevTools protocol connection: commands by id, events collected as they arrive.
struct Cdp {
    ws: tungstenite::WebSocket<TcpStream>,
    next: u64,
    events: Vec<Value>,
}

impl Cdp {
    fn connect(port: u16, url: &str) -> Result<Cdp, String> {
        let stream = TcpStream::connect(("127.0.0.1", port)).map_err(|e| e.to_string())?;
        stream
            .set_read_timeout(Some(Duration::from_secs(10)))
            .map_err(|e| e.to_string())?;
        let (ws, _) = tungstenite::client(url, stream).map_err(|e| e.to_string())?;
        // From now on a read waits briefly, so the caller can keep its own deadlines.
        ws.get_ref()
            .set_read_timeout(Some(Duration::from_millis(200)))
            .map_err(|e| e.to_string())?;
        Ok(Cdp {
            ws,
            next: 1,
            events: Vec::new(),
        })
    }

    /// One message, or `None` when none arrived within the read timeout.
    fn read(&mut self) -> Option<Value> {
        match self.ws.read() {
            Ok(tungstenite::Message::Text(t)) => Some(serde_json::from_str(t.as_str()).unwrap()),
            Ok(_) => None,
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) =>
            {
                None
            }
            Err(e) => panic!("DevTools connection: {e}"),
        }
    }

    /// Sends a command and returns its result, keeping the events that come before it.
    fn send(&mut self, method: &str, params: Value) -> Value {
        let id = self.next;
        self.next += 1;
        let msg = json!({"id": id, "method": method, "params": params}).to_string();
        self.ws.send(tungstenite::Message::text(msg)).unwrap();
        let end = Instant::now() + Duration::from_secs(30);
        while Instant::now() < end {
            match self.read() {
                Some(m) if m["id"] == id => {
                    assert!(m.get("error").is_none(), "{method}: {m}");
                    return m["result"].clone();
                }
                Some(m) => self.events.push(m),
                None => {}
            }
        }
        panic!("no answer to {method} in 30 s");
    }

    /// Waits for the event `method` (kept with the others).
    fn wait_for(&mut self, method: &str) {
        let end = Instant::now() + Duration::from_secs(30);
        while !self.events.iter().any(|e| e["method"] == method) {
            assert!(
                Instant::now() < end,
                "no {method} in 30 s: {:?}",
                self.events
            );
            if let Some(m) = self.read() {
                self.events.push(m);
            }
        }
    }

    /// Reads whatever else arrives within `d`.
    fn drain(&mut self, d: Duration) {
        let end = Instant::now() + d;
        while Instant::now() < end {
            if let Some(m) = self.read() {
                self.events.push(m);
            }
        }
    }

    /// The value of a JavaScript expression in the page.
    fn eval(&mut self, expr: &str) -> Value {
        let r = self.send(
            "Runtime.evaluate",
            json!({"expression": expr, "returnByValue": true}),
        );
        assert!(r.get("exceptionDetails").is_none(), "{expr}: {r}");
        r["result"]["value"].clone()
    }

    /// Console errors, uncaught exceptions and browser log errors (failed loads, CSP, …).
    fn errors(&self) -> Vec<&Value> {
        self.events
            .iter()
            .filter(|e| match e["method"].as_str() {
                Some("Runtime.consoleAPICalled") => {
                    matches!(e["params"]["type"].as_str(), Some("error" | "assert"))
                }
                Some("Runtime.exceptionThrown") => true,
                Some("Log.entryAdded") => e["params"]["entry"]["level"] == "error",
                _ => false,
            })
            .collect()
    }
}

/// What the page's SVG plots measure once laid out.
const MEASURE: &str = r#"JSON.stringify([...document.querySelectorAll('svg.plot')].map(s => {
  const r = s.getBoundingClientRect();
  return { name: s.dataset.plot, w: r.width, h: r.height,
           aw: Number(s.getAttribute('width')), ah: Number(s.getAttribute('height')),
           shapes: s.querySelectorAll('rect, line, circle, path').length,
           texts: s.querySelectorAll('text').length,
           ns: s.namespaceURI };
}))"#;

#[cfg_attr(
    rb2_no_chromium,
    ignore = "no Chromium found at build time (chromium or chromium-browser on PATH, or RB2_CHROMIUM): scripts/test installs it"
)]
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn the_page_loads_in_chromium_with_every_plot_sized_and_no_console_error() {
    let exe = chromium().expect(
        "no Chromium (chromium or chromium-browser on PATH, or RB2_CHROMIUM); scripts/test installs it",
    );
    let tmp = tempfile::tempdir().unwrap();
    let (labs, nodes) = two_labs(tmp.path()).await;
    let addr = labs[0].load_config().unwrap().http.listen.unwrap();
    let url = format!("http://{addr}/");
    let (errors, plots, page) = tokio::task::spawn_blocking(move || {
        let browser = Browser::launch(&exe);
        let mut cdp = browser.page();
        for domain in ["Runtime.enable", "Log.enable", "Page.enable"] {
            cdp.send(domain, json!({}));
        }
        let nav = cdp.send("Page.navigate", json!({"url": url}));
        assert!(nav.get("errorText").is_none(), "navigation failed: {nav}");
        cdp.wait_for("Page.loadEventFired");
        cdp.drain(Duration::from_millis(500));
        let plots: Value = serde_json::from_str(cdp.eval(MEASURE).as_str().unwrap()).unwrap();
        let page = cdp.eval(
            "JSON.stringify({ h1: document.querySelector('h1').textContent, \
             images: document.images.length, scripts: document.scripts.length, \
             campaign: document.querySelector('#pouring .local').textContent })",
        );
        let page: Value = serde_json::from_str(page.as_str().unwrap()).unwrap();
        cdp.drain(Duration::from_millis(300));
        let errors: Vec<Value> = cdp.errors().into_iter().cloned().collect();
        drop(browser);
        (errors, plots, page)
    })
    .await
    .unwrap();
    assert!(errors.is_empty(), "console errors: {errors:#?}");
    assert!(
        page["h1"].as_str().unwrap().starts_with("RB2 leaderboard"),
        "{page}"
    );
    // The hostile campaign is text: no image, no script.
    assert_eq!(page["images"], 0, "{page}");
    assert_eq!(page["scripts"], 0, "{page}");
    assert!(
        page["campaign"].as_str().unwrap().contains(HOSTILE),
        "{page}"
    );
    let names: Vec<&str> = plots
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, PLOTS, "{plots:#}");
    for p in plots.as_array().unwrap() {
        let (w, h, aw, ah) = (
            p["w"].as_f64().unwrap(),
            p["h"].as_f64().unwrap(),
            p["aw"].as_f64().unwrap(),
            p["ah"].as_f64().unwrap(),
        );
        assert_eq!(p["ns"], "http://www.w3.org/2000/svg", "{p}");
        // Laid out at its declared size (or scaled down to fit, keeping its proportions).
        assert!(w >= 200.0 && h >= 100.0 && w <= aw + 0.5, "{p}");
        assert!((w / h - aw / ah).abs() < 0.01, "{p}");
        assert!(
            p["shapes"].as_u64().unwrap() >= 8 && p["texts"].as_u64().unwrap() >= 4,
            "{p}"
        );
    }
    for n in nodes {
        n.shutdown().await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn rb2_plot_writes_the_pages_plots_from_an_export() {
    let tmp = tempfile::tempdir().unwrap();
    let (labs, nodes) = two_labs(tmp.path()).await;
    let addr = labs[0].load_config().unwrap().http.listen.unwrap();
    let (status, page) = rb2_tests::http_get(&addr, "/");
    assert_eq!(status, 200);
    let log = tmp.path().join("log.rb2");
    let (ok, _, err) = rb2_tests::cli(
        BIN,
        &[
            "export",
            "--dir",
            labs[0].0.to_str().unwrap(),
            "--out",
            log.to_str().unwrap(),
        ],
    )
    .await;
    assert!(ok, "{err}");
    let out = tmp.path().join("plots");
    let (ok, stdout, err) = rb2_tests::cli(
        BIN,
        &[
            "--json",
            "plot",
            log.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    )
    .await;
    assert!(ok, "{err}");
    let v: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["digest"].as_str(), Some(digest(&nodes[0]).as_str()));
    assert_eq!(v["missing"], json!([]), "{v}");
    let mut files: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    files.sort();
    let mut expected: Vec<String> = PLOTS.iter().map(|p| format!("{p}.svg")).collect();
    expected.sort();
    assert_eq!(files, expected);
    for name in PLOTS {
        let file = std::fs::read_to_string(out.join(format!("{name}.svg"))).unwrap();
        let svg = file
            .strip_prefix("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n")
            .and_then(|s| s.strip_suffix('\n'))
            .unwrap();
        // The file is the page's drawing, byte for byte, with the SVG namespace declared.
        let inline = svg.replace(" xmlns=\"http://www.w3.org/2000/svg\"", "");
        assert!(
            svg.contains("xmlns=\"http://www.w3.org/2000/svg\""),
            "{name}"
        );
        assert!(
            page.contains(&inline),
            "{name}: the page's plot differs from the file"
        );
    }
    // One task only; a task without results is refused by name.
    let one = tmp.path().join("one");
    let (ok, _, err) = rb2_tests::cli(
        BIN,
        &[
            "plot",
            log.to_str().unwrap(),
            "--out",
            one.to_str().unwrap(),
            "--task",
            "pouring",
        ],
    )
    .await;
    assert!(ok, "{err}");
    assert_eq!(std::fs::read_dir(&one).unwrap().count(), 4);
    let (ok, _, err) = rb2_tests::cli(
        BIN,
        &[
            "plot",
            log.to_str().unwrap(),
            "--out",
            one.to_str().unwrap(),
            "--task",
            "zipping",
        ],
    )
    .await;
    assert!(!ok);
    assert!(err.contains("no counted results on zipping"), "{err}");
    for n in nodes {
        n.shutdown().await;
    }
}
