//! The operators' control socket: JSON lines over a Unix socket (see `docs/protocol.md`).
//!
//! [`protocol`] is the pure wire format, [`server`] the socket and its connections, [`config`] the
//! daemon's configuration and routines. The daemon's state machine implements [`server::Daemon`].

pub mod config;
pub mod protocol;
pub mod server;
