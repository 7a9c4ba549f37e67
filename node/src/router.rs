//! `rb2 router`: a federation's Zenoh router — the zenoh library's own routing in router
//! mode, under the same `[zenoh.tls]` rules as a node, and nothing else: no store, no key,
//! no board. Labs behind NAT or firewalls connect to it (in `client` or `peer` mode) and it
//! routes their pushes, queries and liveliness between them; it can read nothing it could
//! forge, since every record is signed and every board reply is checked by the asker.
//!
//! Why not `zenohd`: it is the same routing code (zenoh 1.10, as the nodes link), but a
//! second binary to build and ship, with a plugin loader a federation does not need; this
//! one takes the same TLS configuration as the nodes and is the federation-only `rb2`
//! build. `deploy/README.md` has the measurements and the recipes.

use rb2_store::lab::{Config, TlsSection, ZenohSection};

use crate::daemon::zenoh_config;
use crate::error::{NodeError, NodeResult};

/// The configuration of a router listening on `listen` and connecting to `connect` (other
/// routers), mutual TLS on every link when `tls` is given.
pub fn router_config(
    listen: &[String],
    connect: &[String],
    tls: Option<TlsSection>,
) -> NodeResult<zenoh::Config> {
    let cfg = Config {
        lab_name: "rb2 router".into(),
        zenoh: ZenohSection {
            mode: "router".into(),
            listen: listen.to_vec(),
            connect: connect.to_vec(),
            multicast_scouting: false,
            tls,
        },
        http: Default::default(),
        sync: Default::default(),
        admin: Default::default(),
        campaigns: Default::default(),
    };
    zenoh_config(&cfg)
}

/// A running router: its session routes until it is closed.
pub struct Router {
    session: zenoh::Session,
}

impl Router {
    pub async fn start(config: zenoh::Config) -> NodeResult<Router> {
        let session = zenoh::open(config)
            .await
            .map_err(|e| NodeError::Zenoh(format!("opening the router: {e}")))?;
        Ok(Router { session })
    }

    pub async fn close(self) {
        let _ = self.session.close().await;
    }
}
