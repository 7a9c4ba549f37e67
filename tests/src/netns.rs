//! A star of Linux network namespaces for the multi-host stories: one router namespace and
//! one namespace per lab, each lab joined to the router by its own veth pair on a private
//! /30 (`10.213.I.0/30`: the router side `.1`, the lab side `.2`, the lab's default route
//! through the router side), with IP forwarding on in the router namespace. So every packet
//! between two labs crosses the router namespace, a link can be cut (`ip link set … down`)
//! and healed, and nothing leaves the namespaces the star created: the root namespace is
//! not joined to them at all.
//!
//! Processes run inside a namespace with `ip netns exec`, which execs the command, so the
//! child is the process itself. `Star` is the guard of everything it made: dropping it,
//! on a panic too, kills its processes and then deletes its namespaces (which deletes
//! their veths). Namespace names carry the test process's id and a tag, so concurrent
//! tests never share one.
//!
//! Requires root and iproute2's `ip`; `tests/build.rs` probes the same at build time and
//! compiles the stories that use this as ignored, with the reason, where it fails.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Why network namespaces cannot be used here, or `None` when they can: the same probe as
/// `tests/build.rs` (root, `ip`, and an `ip netns add` that succeeds).
pub fn unavailable() -> Option<String> {
    let uid = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("Uid:"))
                .and_then(|l| l.split_whitespace().nth(1).map(str::to_owned))
        });
    if uid.as_deref() != Some("0") {
        return Some("not running as root".into());
    }
    // Unique per call: the tests of one process may probe at the same time.
    static PROBES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = PROBES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let probe = format!("rb2-probe-{}-{n}", std::process::id());
    match Command::new("ip").args(["netns", "add", &probe]).output() {
        Err(e) => Some(format!("cannot run `ip`: {e}")),
        Ok(o) if !o.status.success() => Some(format!(
            "`ip netns add` failed: {}",
            String::from_utf8_lossy(&o.stderr).trim()
        )),
        Ok(_) => {
            let _ = Command::new("ip").args(["netns", "del", &probe]).output();
            None
        }
    }
}

/// Runs `ip ARGS`, panicking with its stderr when it fails (a star half built is useless).
fn ip(args: &[&str]) {
    let out = Command::new("ip").args(args).output().expect("ip runs");
    assert!(
        out.status.success(),
        "ip {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr).trim()
    );
}

/// The router namespace and `labs` lab namespaces, with the processes started in them.
pub struct Star {
    router: String,
    labs: Vec<String>,
    children: Vec<Child>,
}

/// Index of a process started with `Star::spawn`.
#[derive(Debug, Clone, Copy)]
pub struct Proc(usize);

impl Star {
    /// Builds the star; `tag` tells this test's namespaces from another's in the same
    /// process. Lab `i` is 1-based, as in its addresses.
    pub fn new(tag: &str, labs: usize) -> Star {
        assert!((1..=250).contains(&labs));
        let prefix = format!("rb2-{}-{tag}", std::process::id());
        let mut star = Star {
            router: format!("{prefix}-r"),
            labs: Vec::new(),
            children: Vec::new(),
        };
        // Every namespace made is in `star` before the next command, so a failure half-way
        // still deletes it.
        ip(&["netns", "add", &star.router]);
        ip(&["-n", &star.router, "link", "set", "lo", "up"]);
        for i in 1..=labs {
            let ns = format!("{prefix}-l{i}");
            ip(&["netns", "add", &ns]);
            star.labs.push(ns.clone());
            let (r_if, r_addr, l_addr) = (
                format!("vr{i}"),
                format!("{}/30", Self::router_side(i)),
                format!("{}/30", Self::lab_addr(i)),
            );
            ip(&[
                "link",
                "add",
                &r_if,
                "netns",
                &star.router,
                "type",
                "veth",
                "peer",
                "name",
                "v0",
                "netns",
                &ns,
            ]);
            ip(&["-n", &star.router, "addr", "add", &r_addr, "dev", &r_if]);
            ip(&["-n", &star.router, "link", "set", &r_if, "up"]);
            ip(&["-n", &ns, "addr", "add", &l_addr, "dev", "v0"]);
            ip(&["-n", &ns, "link", "set", "v0", "up"]);
            ip(&["-n", &ns, "link", "set", "lo", "up"]);
            ip(&[
                "-n",
                &ns,
                "route",
                "add",
                "default",
                "via",
                &Self::router_side(i),
            ]);
        }
        ip(&[
            "netns",
            "exec",
            &star.router,
            "sysctl",
            "-q",
            "-w",
            "net.ipv4.ip_forward=1",
        ]);
        star
    }

    /// The router namespace's address on lab `i`'s link (what lab `i` dials the router by).
    pub fn router_side(i: usize) -> String {
        format!("10.213.{i}.1")
    }

    /// Lab `i`'s address.
    pub fn lab_addr(i: usize) -> String {
        format!("10.213.{i}.2")
    }

    /// The router namespace's addresses, one per lab link (its certificate's SANs).
    pub fn router_addrs(&self) -> Vec<String> {
        (1..=self.labs.len()).map(Self::router_side).collect()
    }

    fn ns(&self, at: Option<usize>) -> &str {
        match at {
            None => &self.router,
            Some(i) => &self.labs[i - 1],
        }
    }

    /// A command that runs `program ARGS` inside lab `at`'s namespace (`None`: the router's).
    pub fn command(&self, at: Option<usize>, program: &str) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", self.ns(at), program]);
        c
    }

    /// Starts `program ARGS` in a namespace, output to `log` (a file), kept until `stop`
    /// or the star's drop.
    pub fn spawn(
        &mut self,
        at: Option<usize>,
        program: &str,
        args: &[&str],
        log: &std::path::Path,
    ) -> Proc {
        let log = std::fs::File::create(log).expect("log file");
        let child = self
            .command(at, program)
            .args(args)
            .env("RB2_LOG", "info")
            .stdin(Stdio::null())
            .stdout(log.try_clone().expect("log file"))
            .stderr(log)
            .spawn()
            .expect("ip netns exec runs");
        self.children.push(child);
        Proc(self.children.len() - 1)
    }

    /// Kills a process started with `spawn` (SIGKILL, as a crash or a pulled plug) and waits
    /// for it.
    pub fn stop(&mut self, p: Proc) {
        let child = &mut self.children[p.0];
        let _ = child.kill();
        child.wait().expect("wait");
    }

    /// Whether a process started with `spawn` is still running.
    pub fn running(&mut self, p: Proc) -> bool {
        matches!(self.children[p.0].try_wait(), Ok(None))
    }

    /// Cuts lab `i`'s link (its router-side veth down: nothing passes either way).
    pub fn cut(&self, i: usize) {
        ip(&["-n", &self.router, "link", "set", &format!("vr{i}"), "down"]);
    }

    /// Heals lab `i`'s link.
    pub fn heal(&self, i: usize) {
        ip(&["-n", &self.router, "link", "set", &format!("vr{i}"), "up"]);
    }

    /// One HTTP/1.0 GET of `path` from `127.0.0.1:port` inside lab `i`'s namespace (bash's
    /// `/dev/tcp`, so no client program is needed): the body on status 200, else `None`.
    pub fn http_get(&self, i: usize, port: u16, path: &str) -> Option<String> {
        let script = format!(
            "exec 3<>/dev/tcp/127.0.0.1/{port} && printf 'GET {path} HTTP/1.0\\r\\nHost: 127.0.0.1\\r\\n\\r\\n' >&3 && cat <&3"
        );
        let out = self
            .command(Some(i), "timeout")
            .args(["5", "bash", "-c", &script])
            .stderr(Stdio::null())
            .output()
            .ok()?;
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        let (head, body) = text.split_once("\r\n\r\n")?;
        (head.split(' ').nth(1) == Some("200")).then(|| body.to_owned())
    }

    /// `http_get` of a JSON document.
    pub fn http_json(&self, i: usize, port: u16, path: &str) -> Option<serde_json::Value> {
        serde_json::from_str(&self.http_get(i, port, path)?).ok()
    }

    /// Waits until lab `i`'s HTTP port answers `/healthz` (at most `timeout`).
    pub fn wait_http(&self, i: usize, port: u16, timeout: Duration) -> bool {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            if self.http_get(i, port, "/healthz").is_some() {
                return true;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        false
    }
}

impl Drop for Star {
    fn drop(&mut self) {
        for child in &mut self.children {
            let _ = child.kill();
            let _ = child.wait();
        }
        for ns in self.labs.iter().chain([&self.router]) {
            let _ = Command::new("ip").args(["netns", "del", ns]).output();
        }
    }
}
