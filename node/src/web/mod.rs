//! The leaderboard over HTTP: `GET /api/board` (the board JSON and its digest) and `GET /`
//! (a self-contained HTML page with the board's plots inline, `plots`, which `rb2 plot` also
//! writes as SVG files), plus the terminal rendering `text::render_text` used by
//! `rb2 leaderboard` and `rb2 reproduce`.
//!
//! Why it is separate from the daemon: presentation only reads a derived `Board`; the node
//! decides when to re-derive and hands boards in through `BoardSource`, so the router can be
//! tested with a fixed board and no store, zenoh or clock.

pub mod format;
pub mod html;
mod influence;
pub mod plots;
pub mod text;

use std::sync::Arc;

use axum::Router;
use axum::extract::State;
use axum::http::{StatusCode, header};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use rb2_ranker::board::{Board, Samples};

use crate::influence::InfluenceState;
pub use html::render_html;
pub use text::render_text;

/// Where the router gets the current board from (the daemon's latest derivation).
pub trait BoardSource: Send + Sync + 'static {
    /// The board, or `None` while the first one is being derived (a node serves before its
    /// first derivation ends, which can take a while on a large log).
    fn board(&self) -> Option<Arc<Board>>;
    /// The board with the trials its local rankings counted (for the plots of metric
    /// distributions), from one derivation. By default, the board alone.
    fn derived(&self) -> Option<(Arc<Board>, Option<Arc<Samples>>)> {
        self.board().map(|b| (b, None))
    }
    /// Campaigns the node is running for its lab (shown on the page; none by default).
    fn campaigns(&self) -> Vec<crate::campaigns::CampaignProgress> {
        Vec::new()
    }
    /// The leave-one-out refits of the board, if this source computes them (none by
    /// default): the page's "what the ranking hangs on" and `GET /api/influence`.
    fn influence(&self) -> crate::influence::InfluenceState {
        crate::influence::InfluenceState::Off
    }
}

/// A fixed board: for tests, `rb2 reproduce --serve` and the like.
impl BoardSource for Arc<Board> {
    fn board(&self) -> Option<Arc<Board>> {
        Some(self.clone())
    }
}

/// What `/api/board` and `/` say before the first board is derived.
pub const DERIVING: &str = "the node started recently and is deriving its first board";

type Source = Arc<dyn BoardSource>;

/// `GET /api/board` and `GET /`.
pub fn router(source: Arc<dyn BoardSource>) -> Router {
    Router::new()
        .route("/", get(page))
        .route("/api/board", get(api_board))
        .route("/api/influence", get(api_influence))
        .with_state(source)
}

/// `{"digest": BLAKE3 of the canonical bytes, "board": the canonical bytes verbatim}`.
async fn api_board(State(source): State<Source>) -> Response {
    let Some(board) = source.board() else {
        return (
            StatusCode::SERVICE_UNAVAILABLE,
            [
                (header::CONTENT_TYPE, "application/json"),
                (header::CACHE_CONTROL, "no-store"),
                (header::RETRY_AFTER, "2"),
            ],
            serde_json::json!({ "error": DERIVING }).to_string(),
        )
            .into_response();
    };
    (
        StatusCode::OK,
        [
            (header::CONTENT_TYPE, "application/json"),
            (header::CACHE_CONTROL, "no-store"),
        ],
        board.document_bytes(),
    )
        .into_response()
}

/// The refits for the board now served: `{"digest", "complete", "total", "not_refitted",
/// "refits"}` (each refit as `rb2 influence --json` prints it); 503 while none is begun for
/// this board, 404 where the source computes none.
async fn api_influence(State(source): State<Source>) -> Response {
    let json = |status: StatusCode, body: String| {
        (
            status,
            [
                (header::CONTENT_TYPE, "application/json"),
                (header::CACHE_CONTROL, "no-store"),
            ],
            body,
        )
            .into_response()
    };
    let Some(board) = source.board() else {
        return json(
            StatusCode::SERVICE_UNAVAILABLE,
            serde_json::json!({ "error": DERIVING }).to_string(),
        );
    };
    let digest = board.digest();
    match source.influence() {
        InfluenceState::Off => json(
            StatusCode::NOT_FOUND,
            serde_json::json!({ "error": "this node computes no influence refits ([http] influence_refits = 0)" })
                .to_string(),
        ),
        InfluenceState::Report(r) if r.digest == digest => {
            let body = serde_json::json!({
                "digest": r.digest,
                "complete": r.complete(),
                "total": r.total,
                "not_refitted": r.not_refitted,
                "refits": r.refits,
            });
            json(StatusCode::OK, body.to_string())
        }
        _ => json(
            StatusCode::SERVICE_UNAVAILABLE,
            serde_json::json!({ "error": "the refits of the current board have not begun yet", "digest": digest })
                .to_string(),
        ),
    }
}

async fn page(State(source): State<Source>) -> Response {
    let Some((board, samples)) = source.derived() else {
        return (
            StatusCode::SERVICE_UNAVAILABLE,
            [
                (header::CACHE_CONTROL, "no-store"),
                (header::RETRY_AFTER, "2"),
            ],
            Html(html::render_deriving()),
        )
            .into_response();
    };
    (
        [(header::CACHE_CONTROL, "no-store")],
        Html(html::render_page(
            &board,
            samples.as_deref(),
            &source.campaigns(),
            &source.influence(),
        )),
    )
        .into_response()
}

#[cfg(test)]
mod tests;
