//! The control socket server against a fake daemon: every robustness case of the protocol.

use danced::control::protocol::{Command, CtlError, ErrorCode, Event};
use danced::control::server::{bind, serve, Daemon};
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::{broadcast, watch};

struct FakeDaemon {
    log: Mutex<Vec<Command>>,
    events: broadcast::Sender<Event>,
}

impl Daemon for FakeDaemon {
    fn handle(&self, command: &Command) -> Result<Value, CtlError> {
        self.log.lock().unwrap().push(command.clone());
        match command {
            Command::Play { routine } if routine == "demo" => {
                let _ = self.events.send(Event {
                    event: "started".into(),
                    routine: Some("demo".into()),
                    song: None,
                    music_s: 0.0,
                    message: None,
                });
                Ok(json!({"state": "dancing", "routine": "demo"}))
            }
            Command::Play { routine } => Err(CtlError::new(
                ErrorCode::UnknownRoutine,
                format!("no routine `{routine}`"),
            )),
            Command::Status => Ok(json!({"state": "idle"})),
            Command::List => Ok(json!({"routines": [{"name": "demo"}]})),
            _ => Ok(json!({})),
        }
    }
    fn events(&self) -> broadcast::Receiver<Event> {
        self.events.subscribe()
    }
}

struct Server {
    path: PathBuf,
    daemon: Arc<FakeDaemon>,
    _dir: tempfile::TempDir,
    stop: watch::Sender<bool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.stop.send(true);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn start() -> Server {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run/danced.sock");
    let std_listener = bind(&path, None).unwrap();
    let (tx, _) = broadcast::channel(16);
    let daemon = Arc::new(FakeDaemon {
        log: Mutex::new(vec![]),
        events: tx,
    });
    let (stop, rx) = watch::channel(false);
    let d = daemon.clone();
    let thread = std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async move {
            let listener = tokio::net::UnixListener::from_std(std_listener).unwrap();
            serve(listener, d, rx).await;
        });
    });
    Server {
        path,
        daemon,
        _dir: dir,
        stop,
        thread: Some(thread),
    }
}

struct Client {
    w: UnixStream,
    r: BufReader<UnixStream>,
}

impl Client {
    fn new(path: &Path) -> Client {
        let s = UnixStream::connect(path).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        Client {
            w: s.try_clone().unwrap(),
            r: BufReader::new(s),
        }
    }
    fn send(&mut self, raw: &[u8]) {
        self.w.write_all(raw).unwrap();
    }
    fn line(&mut self) -> Value {
        let mut l = String::new();
        self.r.read_line(&mut l).unwrap();
        serde_json::from_str(&l).unwrap_or_else(|e| panic!("not JSON ({e}): {l:?}"))
    }
    fn ask(&mut self, req: &str) -> Value {
        self.send(format!("{req}\n").as_bytes());
        self.line()
    }
}

fn code(v: &Value) -> &str {
    v["error"]["code"].as_str().unwrap_or("")
}

#[test]
fn socket_is_created_mode_0660() {
    use std::os::unix::fs::PermissionsExt;
    let s = start();
    let mode = std::fs::metadata(&s.path).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o660);
}

#[test]
fn a_second_daemon_on_the_same_socket_is_refused() {
    let s = start();
    let e = bind(&s.path, None).unwrap_err();
    assert!(e.to_string().contains("already listening"), "{e}");
}

#[test]
fn invalid_json_gets_an_error_and_the_connection_lives_on() {
    let s = start();
    let mut c = Client::new(&s.path);
    let r = c.ask("{this is not json");
    assert_eq!((r["ok"].as_bool(), code(&r)), (Some(false), "invalid_json"));
    let r = c.ask(r#"{"id": 2, "cmd": "status"}"#);
    assert_eq!(
        (r["id"].clone(), r["state"].clone()),
        (json!(2), json!("idle"))
    );
}

#[test]
fn unknown_command_and_unknown_routine() {
    let s = start();
    let mut c = Client::new(&s.path);
    let r = c.ask(r#"{"id": "a", "cmd": "moonwalk"}"#);
    assert_eq!((r["id"].clone(), code(&r)), (json!("a"), "unknown_command"));
    let r = c.ask(r#"{"id": "b", "cmd": "play", "routine": "nope"}"#);
    assert_eq!((r["id"].clone(), code(&r)), (json!("b"), "unknown_routine"));
    let r = c.ask(r#"{"id": "c", "cmd": "play", "routine": "demo"}"#);
    assert_eq!(r["ok"], json!(true));
    assert_eq!(
        s.daemon.log.lock().unwrap().len(),
        2,
        "the unknown command never reached the daemon"
    );
}

#[test]
fn an_overlong_line_is_refused_without_dropping_the_client() {
    let s = start();
    let mut c = Client::new(&s.path);
    let mut big = br#"{"id": 1, "cmd": "status", "pad": ""#.to_vec();
    big.extend(std::iter::repeat_n(b'x', 70 * 1024));
    big.extend_from_slice(b"\"}\n");
    c.send(&big);
    let r = c.line();
    assert_eq!(code(&r), "line_too_long");
    let r = c.ask(r#"{"id": 5, "cmd": "status"}"#);
    assert_eq!(r["id"], json!(5));
    assert!(
        s.daemon.log.lock().unwrap().len() == 1,
        "the overlong line was not handled"
    );
}

#[test]
fn idle_and_vanishing_clients_do_not_disturb_others() {
    let s = start();
    let _idle = UnixStream::connect(&s.path).unwrap();
    {
        let mut gone = UnixStream::connect(&s.path).unwrap();
        gone.write_all(br#"{"id": 1, "cmd": "sta"#).unwrap();
    } // disconnects mid-request
    let mut c = Client::new(&s.path);
    let r = c.ask(r#"{"id": 9, "cmd": "status"}"#);
    assert_eq!(r["id"], json!(9));
    assert!(!s
        .daemon
        .log
        .lock()
        .unwrap()
        .iter()
        .any(|c| *c != Command::Status));
}

#[test]
fn sixty_four_clients_at_once() {
    let s = start();
    let mut clients: Vec<Client> = (0..64).map(|_| Client::new(&s.path)).collect();
    for (i, c) in clients.iter_mut().enumerate() {
        c.send(format!("{{\"id\": {i}, \"cmd\": \"status\"}}\n").as_bytes());
    }
    for (i, c) in clients.iter_mut().enumerate() {
        let r = c.line();
        assert_eq!(r["id"], json!(i));
        assert_eq!(r["ok"], json!(true));
    }
    assert_eq!(s.daemon.log.lock().unwrap().len(), 64);
}

#[test]
fn subscribers_receive_events() {
    let s = start();
    let mut watcher = Client::new(&s.path);
    let r = watcher.ask(r#"{"id": 1, "cmd": "subscribe"}"#);
    assert_eq!(r["subscribed"], json!(true));
    let mut c = Client::new(&s.path);
    assert_eq!(
        c.ask(r#"{"id": 2, "cmd": "play", "routine": "demo"}"#)["ok"],
        json!(true)
    );
    let ev = watcher.line();
    assert_eq!(
        (ev["event"].clone(), ev["routine"].clone()),
        (json!("started"), json!("demo"))
    );
}

#[test]
fn several_requests_in_one_write_get_replies_in_order() {
    let s = start();
    let mut c = Client::new(&s.path);
    c.send(b"{\"id\":1,\"cmd\":\"status\"}\n\n{\"id\":2,\"cmd\":\"list\"}\r\n{\"id\":3,\"cmd\":\"stop\"}\n");
    assert_eq!(c.line()["id"], json!(1));
    let l = c.line();
    assert_eq!(
        (l["id"].clone(), l["routines"][0]["name"].clone()),
        (json!(2), json!("demo"))
    );
    assert_eq!(c.line()["id"], json!(3));
}
