//! The control socket server: accepts operators on a Unix socket and feeds their requests to a
//! [`Daemon`], one JSON object per line, replies and events back on the same connection.
//!
//! Robustness rules (each tested in `tests/control.rs`): a line that is not JSON or names an unknown
//! command gets an error reply and the connection stays open; a line over [`MAX_LINE`] bytes gets
//! `line_too_long` and is skipped up to its newline without being buffered; an idle client costs a
//! parked task and nothing else; a client that goes away mid-line is dropped; past
//! [`MAX_CLIENTS`] connections a newcomer gets one `unavailable` reply and is closed.

use super::protocol::{
    err_reply, ok_reply, parse_request, Command, CtlError, ErrorCode, Event, MAX_LINE,
};
use serde_json::Value;
use std::io;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{UnixListener, UnixStream};
use tokio::sync::{broadcast, mpsc, watch};

/// Most connections served at once.
pub const MAX_CLIENTS: usize = 128;

/// What the socket drives: the daemon's state machine. Calls must return quickly (they hand work to
/// the scheduler thread; they never plan or wait for a dance).
pub trait Daemon: Send + Sync + 'static {
    /// Carries out any command but `subscribe`; the value (an object) is merged into the reply.
    fn handle(&self, command: &Command) -> Result<Value, CtlError>;
    /// A receiver of the daemon's events from now on.
    fn events(&self) -> broadcast::Receiver<Event>;
}

/// Errors in setting up the socket.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SocketError {
    #[error("socket {path}: another danced is already listening there")]
    InUse { path: PathBuf },
    #[error("socket {path}: {source}")]
    Io { path: PathBuf, source: io::Error },
    #[error("socket {path}: group `{group}` does not exist")]
    NoSuchGroup { path: PathBuf, group: String },
}

/// The default socket path: `$DANCED_SOCKET`, else `$XDG_RUNTIME_DIR/danced.sock`, else
/// `/run/danced/danced.sock` (the service's `RuntimeDirectory`).
pub fn default_socket_path() -> PathBuf {
    if let Some(p) = std::env::var_os("DANCED_SOCKET") {
        return PathBuf::from(p);
    }
    match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(d) if !d.is_empty() => PathBuf::from(d).join("danced.sock"),
        _ => PathBuf::from("/run/danced/danced.sock"),
    }
}

/// Binds the socket at `path`, mode 0660, owned by `group` if given. A stale socket file (nobody
/// listening) is replaced; a live one is an error. Creates the parent directory if needed.
pub fn bind(
    path: &Path,
    group: Option<&str>,
) -> Result<std::os::unix::net::UnixListener, SocketError> {
    let io_err = |source| SocketError::Io {
        path: path.to_path_buf(),
        source,
    };
    if let Some(dir) = path.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir).map_err(io_err)?;
        }
    }
    if path.exists() {
        if std::os::unix::net::UnixStream::connect(path).is_ok() {
            return Err(SocketError::InUse {
                path: path.to_path_buf(),
            });
        }
        std::fs::remove_file(path).map_err(io_err)?;
    }
    let listener = std::os::unix::net::UnixListener::bind(path).map_err(io_err)?;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o660)).map_err(io_err)?;
    if let Some(g) = group {
        let gid = group_id(g).ok_or_else(|| SocketError::NoSuchGroup {
            path: path.to_path_buf(),
            group: g.into(),
        })?;
        let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes())
            .map_err(|e| io_err(io::Error::other(e)))?;
        // SAFETY: `c` is a valid NUL-terminated path; uid -1 leaves the owner unchanged.
        if unsafe { libc::chown(c.as_ptr(), u32::MAX, gid) } != 0 {
            return Err(io_err(io::Error::last_os_error()));
        }
    }
    listener.set_nonblocking(true).map_err(io_err)?;
    Ok(listener)
}

fn group_id(name: &str) -> Option<libc::gid_t> {
    let c = std::ffi::CString::new(name).ok()?;
    // SAFETY: getgrnam returns a pointer to static storage or null; we read one field at once.
    let g = unsafe { libc::getgrnam(c.as_ptr()) };
    if g.is_null() {
        None
    } else {
        Some(unsafe { (*g).gr_gid })
    }
}

/// Serves connections until `shutdown` turns true. Each connection runs on its own task.
pub async fn serve<D: Daemon>(
    listener: UnixListener,
    daemon: Arc<D>,
    mut shutdown: watch::Receiver<bool>,
) {
    let clients = Arc::new(AtomicUsize::new(0));
    loop {
        tokio::select! {
            _ = shutdown.changed() => {
                if *shutdown.borrow() { break; }
            }
            accepted = listener.accept() => {
                let Ok((stream, _)) = accepted else { continue };
                if clients.load(Ordering::SeqCst) >= MAX_CLIENTS {
                    tokio::spawn(refuse(stream));
                    continue;
                }
                clients.fetch_add(1, Ordering::SeqCst);
                let (d, c) = (daemon.clone(), clients.clone());
                tokio::spawn(async move {
                    connection(stream, d).await;
                    c.fetch_sub(1, Ordering::SeqCst);
                });
            }
        }
    }
}

async fn refuse(mut stream: UnixStream) {
    let e = CtlError::new(
        ErrorCode::Unavailable,
        format!("too many clients (at most {MAX_CLIENTS})"),
    );
    let _ = stream
        .write_all(format!("{}\n", err_reply(&Value::Null, &e)).as_bytes())
        .await;
}

/// One client: a reader loop here, a writer task fed by replies and (after `subscribe`) events.
async fn connection<D: Daemon>(stream: UnixStream, daemon: Arc<D>) {
    let (mut rd, mut wr) = stream.into_split();
    let (tx, mut rx) = mpsc::channel::<String>(64);
    let writer = tokio::spawn(async move {
        while let Some(mut line) = rx.recv().await {
            line.push('\n');
            if wr.write_all(line.as_bytes()).await.is_err() {
                break;
            }
        }
    });
    let mut buf = vec![0u8; 8192];
    let mut line: Vec<u8> = Vec::with_capacity(256);
    let mut overlong = false;
    let mut events_task: Option<tokio::task::JoinHandle<()>> = None;
    'read: loop {
        let n = match rd.read(&mut buf).await {
            Ok(0) | Err(_) => break,
            Ok(n) => n,
        };
        let mut rest = &buf[..n];
        while !rest.is_empty() {
            let (chunk, done) = match rest.iter().position(|&b| b == b'\n') {
                Some(i) => (&rest[..i], Some(i + 1)),
                None => (rest, None),
            };
            if !overlong {
                if line.len() + chunk.len() > MAX_LINE {
                    overlong = true;
                    line.clear();
                } else {
                    line.extend_from_slice(chunk);
                }
            }
            let Some(skip) = done else { break };
            rest = &rest[skip..];
            let reply = if overlong {
                overlong = false;
                err_reply(
                    &Value::Null,
                    &CtlError::new(
                        ErrorCode::LineTooLong,
                        format!("a request line may be at most {MAX_LINE} bytes"),
                    ),
                )
            } else {
                let text = String::from_utf8_lossy(&line);
                let text = text.trim();
                if text.is_empty() {
                    line.clear();
                    continue;
                }
                match parse_request(text) {
                    Err((id, e)) => err_reply(&id, &e),
                    Ok(req) if req.command == Command::Subscribe => {
                        if events_task.is_none() {
                            events_task = Some(spawn_events(daemon.events(), tx.clone()));
                        }
                        ok_reply(&req.id, serde_json::json!({"subscribed": true}))
                    }
                    Ok(req) => match daemon.handle(&req.command) {
                        Ok(body) => ok_reply(&req.id, body),
                        Err(e) => err_reply(&req.id, &e),
                    },
                }
            };
            line.clear();
            if tx.send(reply).await.is_err() {
                break 'read;
            }
        }
    }
    if let Some(t) = events_task {
        t.abort();
        let _ = t.await;
    }
    drop(tx);
    let _ = writer.await;
}

fn spawn_events(
    mut events: broadcast::Receiver<Event>,
    tx: mpsc::Sender<String>,
) -> tokio::task::JoinHandle<()> {
    tokio::spawn(async move {
        loop {
            match events.recv().await {
                Ok(ev) => {
                    let Ok(line) = serde_json::to_string(&ev) else {
                        continue;
                    };
                    if tx.send(line).await.is_err() {
                        break;
                    }
                }
                Err(broadcast::error::RecvError::Lagged(_)) => continue,
                Err(broadcast::error::RecvError::Closed) => break,
            }
        }
    })
}
