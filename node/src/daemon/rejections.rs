//! Refused records in the log, rate-limited: the first few of every window at WARN, each
//! naming where it came from (the live push and its lab/seq key, a peer's range, the admin
//! API), then only a count per reason, written when the window closes. A peer flooding a
//! node with garbage must not flood the operator's log, and the operator still learns how
//! much was refused and why. Beside the log it keeps what `/metrics` and `rb2 status` show:
//! a count per reason since start, and the last few rejections in full.

use std::collections::{BTreeMap, VecDeque};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use rb2_store::ledger::Rejection;

/// How long one window lasts.
pub const WINDOW: Duration = Duration::from_secs(5);
/// Rejections logged one by one per window; the rest are counted.
pub const LOGGED_PER_WINDOW: u32 = 5;
/// The last rejections kept in full for `rb2 status`.
pub const RECENT: usize = 20;
/// A kept reason's sentence is cut to this many characters (it may quote a peer's bytes).
const REASON_CHARS: usize = 300;

/// One rejection as `rb2 status` shows it.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct RecentRejection {
    /// Wall clock, milliseconds since the Unix epoch.
    pub time_ms: u64,
    pub origin: String,
    pub lab: Option<String>,
    pub seq: Option<u64>,
    pub kind: String,
    pub reason: String,
}

#[derive(Default)]
struct Seen {
    /// Reason kind → rejections since the node started.
    totals: BTreeMap<&'static str, u64>,
    recent: VecDeque<RecentRejection>,
}

struct Window {
    started: Instant,
    logged: u32,
    /// Reason kind → rejections not logged one by one.
    suppressed: BTreeMap<&'static str, u64>,
}

/// The node's rate limiter for rejection logs.
pub struct RejectionLog {
    window: Mutex<Window>,
    seen: Mutex<Seen>,
}

impl Default for RejectionLog {
    fn default() -> Self {
        RejectionLog {
            window: Mutex::new(Window {
                started: Instant::now(),
                logged: 0,
                suppressed: BTreeMap::new(),
            }),
            seen: Mutex::default(),
        }
    }
}

impl RejectionLog {
    /// Logs (or counts) one refused record that came from `origin`.
    pub fn note(&self, origin: &str, r: &Rejection) {
        if let Ok(mut seen) = self.seen.lock() {
            *seen.totals.entry(r.reason.kind()).or_default() += 1;
            if seen.recent.len() == RECENT {
                seen.recent.pop_front();
            }
            seen.recent.push_back(RecentRejection {
                time_ms: rb2_store::clock::now_ms(),
                origin: origin.chars().take(REASON_CHARS).collect(),
                lab: r.lab.map(|l| l.to_hex()),
                seq: r.seq,
                kind: r.reason.kind().to_string(),
                reason: r.reason.to_string().chars().take(REASON_CHARS).collect(),
            });
        }
        let Ok(mut w) = self.window.lock() else {
            return;
        };
        roll(&mut w);
        if w.logged < LOGGED_PER_WINDOW {
            w.logged += 1;
            tracing::warn!(
                origin,
                lab = ?r.lab.map(|l| l.short()),
                seq = ?r.seq,
                reason = %r.reason,
                "record rejected"
            );
        } else {
            *w.suppressed.entry(r.reason.kind()).or_default() += 1;
        }
    }

    /// Rejections per reason since the node started.
    pub fn totals(&self) -> BTreeMap<&'static str, u64> {
        self.seen
            .lock()
            .map(|s| s.totals.clone())
            .unwrap_or_default()
    }

    /// The last [`RECENT`] rejections, oldest first.
    pub fn recent(&self) -> Vec<RecentRejection> {
        self.seen
            .lock()
            .map(|s| s.recent.iter().cloned().collect())
            .unwrap_or_default()
    }

    /// Writes the closed window's counts, if it has closed (the sync loop calls this on
    /// every tick, so a flood that stops is still reported).
    pub fn flush_if_due(&self) {
        if let Ok(mut w) = self.window.lock() {
            roll(&mut w);
        }
    }
}

fn roll(w: &mut Window) {
    if w.started.elapsed() < WINDOW {
        return;
    }
    if !w.suppressed.is_empty() {
        let total: u64 = w.suppressed.values().sum();
        let by_reason = w
            .suppressed
            .iter()
            .map(|(k, n)| format!("{k} ×{n}"))
            .collect::<Vec<_>>()
            .join(", ");
        tracing::warn!(
            suppressed = total,
            by_reason = %by_reason,
            window_s = WINDOW.as_secs(),
            "more records rejected than logged one by one"
        );
    }
    w.started = Instant::now();
    w.logged = 0;
    w.suppressed.clear();
}
