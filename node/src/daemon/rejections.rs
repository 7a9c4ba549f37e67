//! Refused records in the log, rate-limited: the first few of every window at WARN, each
//! naming where it came from (the live push and its lab/seq key, a peer's range, the admin
//! API), then only a count per reason, written when the window closes. A peer flooding a
//! node with garbage must not flood the operator's log, and the operator still learns how
//! much was refused and why.

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use rb2_store::ledger::Rejection;

/// How long one window lasts.
pub const WINDOW: Duration = Duration::from_secs(5);
/// Rejections logged one by one per window; the rest are counted.
pub const LOGGED_PER_WINDOW: u32 = 5;

struct Window {
    started: Instant,
    logged: u32,
    /// Reason kind → rejections not logged one by one.
    suppressed: BTreeMap<&'static str, u64>,
}

/// The node's rate limiter for rejection logs.
pub struct RejectionLog {
    window: Mutex<Window>,
}

impl Default for RejectionLog {
    fn default() -> Self {
        RejectionLog {
            window: Mutex::new(Window {
                started: Instant::now(),
                logged: 0,
                suppressed: BTreeMap::new(),
            }),
        }
    }
}

impl RejectionLog {
    /// Logs (or counts) one refused record that came from `origin`.
    pub fn note(&self, origin: &str, r: &Rejection) {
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
