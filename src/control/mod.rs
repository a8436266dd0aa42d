//! The operators' control socket: JSON lines over a Unix socket (owner: issue 8).
