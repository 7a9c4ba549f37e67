//! The campaign journal: one line per finished trial, appended and flushed to disk before the
//! next trial starts, so a crash (kill -9, power loss) loses at most the trial in progress.
//!
//! A line is the JSON of a [`JournalEntry`] followed by `\n`. On open, a last line without its
//! newline or that does not parse is the torn tail of a write that never finished: it is cut
//! off (that trial runs again). Any other bad line, or a slot journaled twice, or an entry
//! that does not match the plan's slot, is an error naming the line: a journal is never
//! silently repaired into something else.

// Parses a file the user controls: no index or slice may panic.
#![deny(clippy::indexing_slicing, clippy::string_slice)]

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::plan::CampaignPlan;

/// One finished trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JournalEntry {
    /// Position in the plan's schedule.
    pub slot: usize,
    pub method: String,
    pub object: u16,
    pub position: u16,
    pub metric: f64,
    pub success: bool,
}

/// Why a journal cannot be read or written.
#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "{path} is open for writing by another run of this campaign (a node or `rb2 campaign run`); \
         wait for it to finish, or stop it"
    )]
    Busy { path: PathBuf },
    #[error("{path} line {line}: {why}")]
    Bad {
        path: PathBuf,
        line: usize,
        why: String,
    },
}

/// An open journal: the trials finished so far, and the file to append to.
pub struct Journal {
    path: PathBuf,
    file: File,
    done: BTreeMap<usize, JournalEntry>,
}

impl Journal {
    /// Opens (or creates) the journal at `path` for `plan`, cutting a torn last line.
    pub fn open(path: &Path, plan: &CampaignPlan) -> Result<Journal, JournalError> {
        let io = |source| JournalError::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(io)?;
        // One writer per journal: two runs appending to one file would run trials twice
        // (each sees the other's slots as not done) and could tear each other's lines. The
        // lock is advisory and held as long as the journal is open; the OS drops it with the
        // process, so a run killed with SIGKILL leaves nothing to clean up.
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                return Err(JournalError::Busy {
                    path: path.to_path_buf(),
                });
            }
            // A file system without locks (some network mounts): run unguarded, as before.
            Err(std::fs::TryLockError::Error(e)) if e.kind() == std::io::ErrorKind::Unsupported => {
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(io(e)),
        }
        let (done, good, len) = Self::parse(path, plan)?;
        if good < len {
            file.set_len(good as u64).map_err(io)?;
            file.sync_all().map_err(io)?;
        }
        Ok(Journal {
            path: path.to_path_buf(),
            file,
            done,
        })
    }

    /// The finished trials of the journal at `path`, read only: for status and results
    /// while a runner (another process, or the node) may be appending to it. A torn last
    /// line is left alone (it is the runner's write in progress).
    pub fn read(
        path: &Path,
        plan: &CampaignPlan,
    ) -> Result<BTreeMap<usize, JournalEntry>, JournalError> {
        Ok(Self::parse(path, plan)?.0)
    }

    /// (finished trials, bytes of whole good lines, file length).
    #[allow(clippy::type_complexity)]
    fn parse(
        path: &Path,
        plan: &CampaignPlan,
    ) -> Result<(BTreeMap<usize, JournalEntry>, usize, usize), JournalError> {
        let io = |source| JournalError::Io {
            path: path.to_path_buf(),
            source,
        };
        let bytes = match std::fs::read(path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
            Err(e) => return Err(io(e)),
        };
        let mut done = BTreeMap::new();
        let mut good = 0usize;
        let mut rest = bytes.as_slice();
        let mut line_no = 0usize;
        while !rest.is_empty() {
            line_no += 1;
            let Some(nl) = rest.iter().position(|&b| b == b'\n') else {
                break; // torn tail: no newline
            };
            let (line, after) = rest.split_at(nl);
            let after = after.get(1..).unwrap_or_default();
            let bad = |why: String| JournalError::Bad {
                path: path.to_path_buf(),
                line: line_no,
                why,
            };
            match serde_json::from_slice::<JournalEntry>(line) {
                Ok(e) => {
                    check(plan, &e).map_err(bad)?;
                    if done.insert(e.slot, e).is_some() {
                        return Err(bad("a slot journaled twice".into()));
                    }
                }
                // A complete line that does not parse is corruption, unless it is the last
                // one (a torn write whose newline landed).
                Err(e) if !after.is_empty() => return Err(bad(e.to_string())),
                Err(_) => break,
            }
            good += nl + 1;
            rest = after;
        }
        Ok((done, good, bytes.len()))
    }

    /// Finished trials by slot.
    pub fn done(&self) -> &BTreeMap<usize, JournalEntry> {
        &self.done
    }

    /// Appends a finished trial and flushes it to disk before returning.
    pub fn append(&mut self, entry: JournalEntry) -> Result<(), JournalError> {
        let io = |source| JournalError::Io {
            path: self.path.clone(),
            source,
        };
        let mut line = serde_json::to_vec(&entry).unwrap_or_default();
        line.push(b'\n');
        self.file.write_all(&line).map_err(io)?;
        self.file.sync_data().map_err(io)?;
        self.done.insert(entry.slot, entry);
        Ok(())
    }
}

/// An entry must name a slot of the plan, with that slot's method and instance.
fn check(plan: &CampaignPlan, e: &JournalEntry) -> Result<(), String> {
    let slot = plan
        .schedule
        .get(e.slot)
        .ok_or_else(|| format!("slot {} is not in the plan", e.slot))?;
    let method = plan
        .methods
        .get(slot.method)
        .ok_or_else(|| format!("slot {} names no method", e.slot))?;
    if method.name != e.method {
        return Err(format!(
            "slot {} is {}'s, not {}'s",
            e.slot, method.name, e.method
        ));
    }
    if !e.metric.is_finite() || !(0.0..=1.0).contains(&e.metric) {
        return Err(format!("metric {} is not in [0, 1]", e.metric));
    }
    Ok(())
}
