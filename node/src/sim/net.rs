//! The simulated network: one seeded world that every node's [`Sim`] transport sends
//! through. Each message (a live push, a heads or proofs answer, a feed reply chunk) is
//! dropped, duplicated and delayed by draws from the world's one RNG; delays reorder them;
//! a message is delivered only if sender and receiver are both up and in the same
//! partition group when it arrives. Answers are computed from the replying node's real
//! store and ledger by the same functions the Zenoh queryables use.
//!
//! Everything runs on one current-thread tokio runtime with paused time, so the order of
//! events is a function of the seed alone.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use rb2_protocol::ids::LabId;

use super::rng::Rng;
use crate::daemon::transport::{Ask, Payload, Replies, Reply, Transport};
use crate::daemon::{Shared, feed_chunk, feed_window, heads_reply, proofs_reply};
use crate::error::NodeResult;

/// How the network misbehaves (rates in permille, delays in ms).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Faults {
    pub drop: u64,
    pub duplicate: u64,
    pub max_delay_ms: u64,
    /// A feed reply is cut off after a chunk.
    pub truncate: u64,
}

impl Faults {
    /// What the network does after the last heal: delays (hence reordering), nothing lost.
    pub fn calm(max_delay_ms: u64) -> Faults {
        Faults {
            drop: 0,
            duplicate: 0,
            max_delay_ms,
            truncate: 0,
        }
    }
}

/// The world every simulated node shares.
pub struct World {
    pub rng: Rng,
    pub faults: Faults,
    /// Partition group of each node; nodes talk only within a group.
    pub group: Vec<u8>,
    /// Each node's current incarnation (`None` while crashed).
    pub nodes: Vec<Option<Arc<Shared<Sim>>>>,
    pub labs: Vec<LabId>,
    /// A running hash of every delivery, for the determinism check.
    pub trace: u64,
    pub delivered: u64,
    pub lost: u64,
}

impl World {
    pub fn reachable(&self, a: usize, b: usize) -> bool {
        let up = |i: usize| self.nodes.get(i).is_some_and(Option::is_some);
        a != b && up(a) && up(b) && self.group.get(a) == self.group.get(b)
    }

    fn delay(&mut self) -> Duration {
        Duration::from_millis(self.rng.below(self.faults.max_delay_ms + 1))
    }

    /// How many copies of one message arrive: 0 (dropped), 1, or 2 (duplicated).
    fn copies(&mut self) -> usize {
        if self.rng.chance(self.faults.drop) {
            self.lost += 1;
            0
        } else if self.rng.chance(self.faults.duplicate) {
            2
        } else {
            1
        }
    }

    pub fn note(&mut self, what: u64) {
        self.trace = (self.trace ^ what).wrapping_mul(0x0100_0000_01b3);
    }

    fn node(&self, i: usize) -> Option<Arc<Shared<Sim>>> {
        self.nodes.get(i).cloned().flatten()
    }
}

/// A handle on the world.
#[derive(Clone)]
pub struct Net {
    world: Arc<Mutex<World>>,
    /// The virtual wall clock's origin (ms since the epoch at virtual time zero).
    pub epoch_ms: u64,
    pub start: tokio::time::Instant,
}

impl Net {
    pub fn new(world: World, epoch_ms: u64) -> Net {
        Net {
            world: Arc::new(Mutex::new(world)),
            epoch_ms,
            start: tokio::time::Instant::now(),
        }
    }

    /// The world, locked (never held across an await).
    pub fn world(&self) -> MutexGuard<'_, World> {
        match self.world.lock() {
            Ok(w) => w,
            Err(p) => p.into_inner(),
        }
    }

    pub fn now_ms(&self) -> u64 {
        self.epoch_ms + self.start.elapsed().as_millis() as u64
    }

    /// Sends `bytes` from `from` (`None`: from outside, an adversary's own link) to node
    /// `to` as a live push, through the faults; `proof` says which channel.
    pub fn push(&self, from: Option<usize>, to: usize, bytes: Vec<u8>, proof: bool) {
        // An adversary's own link loses nothing (its pushes are what the seed is about).
        let copies = match from {
            Some(_) => self.world().copies(),
            None => 1,
        };
        for _ in 0..copies {
            let delay = self.world().delay();
            let (net, bytes) = (self.clone(), bytes.clone());
            tokio::spawn(async move {
                tokio::time::sleep(delay).await;
                net.deliver_push(from, to, bytes, proof).await;
            });
        }
    }

    async fn deliver_push(&self, from: Option<usize>, to: usize, bytes: Vec<u8>, proof: bool) {
        let node = {
            let mut w = self.world();
            let ok = match from {
                Some(f) => w.reachable(f, to),
                None => w.node(to).is_some(),
            };
            if !ok {
                w.lost += 1;
                return;
            }
            w.delivered += 1;
            w.note(fingerprint(&bytes) ^ to as u64);
            w.node(to)
        };
        let Some(node) = node else { return };
        // As the Zenoh subscriber callbacks do: the budget first, then the queue.
        if proof {
            if bytes.len() > crate::daemon::MAX_PROOF_BYTES {
                return;
            }
            let Some(_held) = node.budget.take(bytes.len()) else {
                return;
            };
            let _ = crate::daemon::accept_proofs(&node, vec![bytes], "live push").await;
        } else {
            let Some(_held) = node.budget.take(bytes.len()) else {
                return;
            };
            let _ = crate::daemon::ingest(&node, vec![bytes], "live push").await;
        }
    }
}

fn fingerprint(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// One node's view of the network.
pub struct Sim {
    pub net: Net,
    pub me: usize,
}

/// Answers in flight to one query: each from a peer, delivered after its delay if the peer
/// is still reachable then.
pub struct SimReplies {
    net: Net,
    me: usize,
    queue: VecDeque<(Duration, usize, LabId, Vec<u8>)>,
}

impl Payload for Vec<u8> {
    fn len(&self) -> usize {
        Vec::len(self)
    }
    fn bytes(&self) -> std::borrow::Cow<'_, [u8]> {
        std::borrow::Cow::Borrowed(self)
    }
}

impl Replies for SimReplies {
    type Payload = Vec<u8>;
    async fn next(&mut self) -> Option<Reply<Vec<u8>>> {
        loop {
            let (delay, from, node, payload) = self.queue.pop_front()?;
            tokio::time::sleep(delay).await;
            let mut w = self.net.world();
            if w.reachable(self.me, from) {
                w.delivered += 1;
                w.note(fingerprint(&payload) ^ ((self.me as u64) << 32));
                return Some(Reply::Data {
                    node: Some(node),
                    payload,
                });
            }
            w.lost += 1;
        }
    }
}

impl Sim {
    fn replies(&self, mut answers: Vec<(Duration, usize, LabId, Vec<u8>)>) -> SimReplies {
        // Answers arrive in the order of their delays (a stable sort: ties keep the draw
        // order), each after the one before it.
        answers.sort_by_key(|a| a.0);
        let mut at = Duration::ZERO;
        let queue = answers
            .into_iter()
            .map(|(d, from, node, p)| {
                let wait = d.saturating_sub(at);
                at = at.max(d);
                (wait, from, node, p)
            })
            .collect();
        SimReplies {
            net: self.net.clone(),
            me: self.me,
            queue,
        }
    }
}

impl Transport for Sim {
    type Replies = SimReplies;

    async fn publish_record(&self, _lab: &LabId, _seq: u64, bytes: Vec<u8>) {
        let n = self.net.world().nodes.len();
        for to in (0..n).filter(|t| *t != self.me) {
            self.net.push(Some(self.me), to, bytes.clone(), false);
        }
    }

    async fn publish_proof(&self, bytes: Vec<u8>) {
        let n = self.net.world().nodes.len();
        for to in (0..n).filter(|t| *t != self.me) {
            self.net.push(Some(self.me), to, bytes.clone(), true);
        }
    }

    async fn ask_peers(&self, ask: Ask) -> NodeResult<SimReplies> {
        let answers = {
            let mut w = self.net.world();
            let mut answers = Vec::new();
            for peer in 0..w.nodes.len() {
                if !w.reachable(self.me, peer) {
                    continue;
                }
                let Some(node) = w.node(peer) else { continue };
                let payload = match ask {
                    Ask::Heads => match node.state.lock() {
                        Ok(st) => heads_reply(&st.ledger),
                        Err(_) => continue,
                    },
                    Ask::Proofs => match proofs_reply(&node.store) {
                        Ok(p) => p,
                        Err(_) => continue,
                    },
                };
                for _ in 0..w.copies() {
                    let d = w.delay();
                    answers.push((d, peer, node.me, payload.clone()));
                }
            }
            answers
        };
        Ok(self.replies(answers))
    }

    async fn fetch(&self, node: &LabId, lab: &LabId, from: u64, to: u64) -> NodeResult<SimReplies> {
        // The query travels first.
        let delay = self.net.world().delay();
        tokio::time::sleep(delay).await;
        let answers = {
            let mut w = self.net.world();
            let peer = w.labs.iter().position(|l| l == node);
            let mut answers = Vec::new();
            if let Some(peer) = peer
                && w.reachable(self.me, peer)
                && let Some(n) = w.node(peer)
            {
                let (mut at, to) = feed_window(from, to);
                while let Ok(Some(chunk)) = feed_chunk(&n.store, lab, &mut at, to) {
                    for _ in 0..w.copies() {
                        let d = w.delay();
                        answers.push((d, peer, n.me, chunk.clone()));
                    }
                    let truncate = w.faults.truncate;
                    if w.rng.chance(truncate) {
                        w.lost += 1;
                        break;
                    }
                }
            }
            answers
        };
        Ok(self.replies(answers))
    }

    fn now_ms(&self) -> u64 {
        self.net.now_ms()
    }

    async fn offload<R: Send + 'static>(
        &self,
        f: impl FnOnce() -> R + Send + 'static,
    ) -> NodeResult<R> {
        // Inline: one thread, so the order of everything is the seed's.
        Ok(f())
    }
}
