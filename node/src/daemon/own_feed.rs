//! Lifting the gate a salvaged store puts on signing ([`Store::own_feed_unconfirmed`]).
//!
//! A store salvaged from a damaged file may have lost this lab's latest records, which its
//! peers still hold; a record signed at one of those seqs would fork the lab's feed and the
//! proof of it would freeze the lab. So the lab signs nothing until a pull round shows that
//! no peer holds more of its own feed: at least one admitted lab's node answered with a head
//! for this lab, and after the round's fetches no peer that is not demoted claims a head at
//! or beyond this node's next seq. A liar claiming more than it serves is demoted by the
//! round and stops counting, so it delays the lift by a round, no more.
//!
//! [`Store::own_feed_unconfirmed`]: rb2_store::db::Store::own_feed_unconfirmed

use rb2_protocol::feed::FeedValidator;
use rb2_protocol::ids::LabId;
use rb2_protocol::sync::Heads;

use super::{Shared, Transport};
use crate::error::{NodeError, NodeResult};

/// After a pull round with `answers`: clears the gate if the peers show this lab's own feed
/// complete. Returns whether the gate is (still) closed.
pub(crate) fn after_round<N: Transport>(
    shared: &Shared<N>,
    answers: &[(LabId, Heads)],
) -> NodeResult<bool> {
    if !shared.store.own_feed_unconfirmed()? {
        return Ok(false);
    }
    let me = shared.me;
    let complete = {
        let st = shared.state.lock().map_err(|_| NodeError::Poisoned)?;
        let demoted = shared.demoted.lock().map_err(|_| NodeError::Poisoned)?;
        let next = st.ledger.feed(&me).map_or(0, FeedValidator::next_seq);
        let peers = || answers.iter().filter(|(node, _)| *node != me);
        let seen = peers().any(|(node, heads)| {
            st.ledger.feed(node).is_some() && !demoted.contains_key(node) && heads.contains_key(&me)
        });
        let ahead = peers().any(|(node, heads)| {
            !demoted.contains_key(node) && heads.get(&me).is_some_and(|(seq, _)| *seq >= next)
        });
        if ahead {
            tracing::info!(
                next,
                "this lab's own feed is behind a peer's copy: still pulling it back, signing nothing"
            );
        }
        seen && !ahead
    };
    if complete {
        shared.store.set_own_feed_unconfirmed(false)?;
        tracing::info!("a peer has shown this lab's own feed complete: the node signs again");
    }
    Ok(!complete)
}
