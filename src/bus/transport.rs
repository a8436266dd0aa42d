//! Byte transports under a bus: [`SerialTransport`] (any serial device path: a USB adapter, a
//! pseudo-terminal), [`MemoryTransport`] (an in-process pair) and [`PtyMaster`] (the device side of a
//! pseudo-terminal from [`Pty::open`], for fake servos and tests).

use std::collections::VecDeque;
use std::fs::File;
use std::io::{self, Read, Write};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::path::PathBuf;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// A byte pipe to a bus: write all bytes, read with a deadline, discard pending input.
pub trait Transport: Send {
    /// Writes all of `bytes`.
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Reads what is available into `buf`, waiting until `deadline` at most; `Ok(0)` means the
    /// deadline passed with nothing to read. An error means the port failed or is gone.
    fn read(&mut self, buf: &mut [u8], deadline: Instant) -> io::Result<usize>;
    /// Drops bytes received and not yet read (a late reply to an earlier request).
    fn discard_input(&mut self) -> io::Result<()>;
}

impl<T: Transport + ?Sized> Transport for Box<T> {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        (**self).write_all(bytes)
    }
    fn read(&mut self, buf: &mut [u8], deadline: Instant) -> io::Result<usize> {
        (**self).read(buf, deadline)
    }
    fn discard_input(&mut self) -> io::Result<()> {
        (**self).discard_input()
    }
}

/// A serial port through the `serialport` crate: 8 data bits, no parity, one stop bit, no flow
/// control, raw mode.
pub struct SerialTransport {
    port: Box<dyn serialport::SerialPort>,
}

impl std::fmt::Debug for SerialTransport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SerialTransport")
            .field("port", &self.port.name())
            .finish()
    }
}

impl SerialTransport {
    /// Opens `path` at `baud`.
    pub fn open(path: &str, baud: u32) -> io::Result<Self> {
        let port = serialport::new(path, baud)
            .data_bits(serialport::DataBits::Eight)
            .parity(serialport::Parity::None)
            .stop_bits(serialport::StopBits::One)
            .flow_control(serialport::FlowControl::None)
            .timeout(Duration::from_millis(10))
            .open()
            .map_err(io::Error::from)?;
        Ok(SerialTransport { port })
    }
}

impl Transport for SerialTransport {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.port.write_all(bytes)?;
        self.port.flush()
    }

    fn read(&mut self, buf: &mut [u8], deadline: Instant) -> io::Result<usize> {
        let now = Instant::now();
        if now >= deadline {
            return Ok(0);
        }
        self.port
            .set_timeout(deadline - now)
            .map_err(io::Error::from)?;
        match self.port.read(buf) {
            Ok(0) => Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                "the port closed",
            )),
            Ok(n) => Ok(n),
            Err(e)
                if e.kind() == io::ErrorKind::TimedOut || e.kind() == io::ErrorKind::WouldBlock =>
            {
                Ok(0)
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => Ok(0),
            Err(e) => Err(e),
        }
    }

    fn discard_input(&mut self) -> io::Result<()> {
        self.port
            .clear(serialport::ClearBuffer::Input)
            .map_err(io::Error::from)
    }
}

#[derive(Debug, Default)]
struct Pipe {
    bytes: VecDeque<u8>,
    closed: bool,
}

#[derive(Debug, Default)]
struct Shared {
    pipe: Mutex<Pipe>,
    ready: Condvar,
}

/// One end of an in-process byte pipe pair ([`MemoryTransport::pair`]). Dropping or
/// [`close`](MemoryTransport::close)-ing either end makes the other end's reads and writes fail,
/// as a port that disappears.
#[derive(Debug)]
pub struct MemoryTransport {
    rx: Arc<Shared>,
    tx: Arc<Shared>,
}

impl MemoryTransport {
    /// Two connected ends: what one writes the other reads.
    pub fn pair() -> (MemoryTransport, MemoryTransport) {
        let a = Arc::new(Shared::default());
        let b = Arc::new(Shared::default());
        (
            MemoryTransport {
                rx: a.clone(),
                tx: b.clone(),
            },
            MemoryTransport { rx: b, tx: a },
        )
    }

    /// Closes both directions (the other end sees a broken pipe).
    pub fn close(&self) {
        for s in [&self.rx, &self.tx] {
            s.pipe.lock().unwrap_or_else(|e| e.into_inner()).closed = true;
            s.ready.notify_all();
        }
    }

    /// A handle that can close this pair from elsewhere (e.g. to pull the plug mid-run in a test).
    pub fn closer(&self) -> MemoryCloser {
        MemoryCloser {
            rx: self.rx.clone(),
            tx: self.tx.clone(),
        }
    }
}

/// Closes a [`MemoryTransport`] pair from another thread.
#[derive(Debug, Clone)]
pub struct MemoryCloser {
    rx: Arc<Shared>,
    tx: Arc<Shared>,
}

impl MemoryCloser {
    /// Closes both directions.
    pub fn close(&self) {
        for s in [&self.rx, &self.tx] {
            s.pipe.lock().unwrap_or_else(|e| e.into_inner()).closed = true;
            s.ready.notify_all();
        }
    }
}

impl Drop for MemoryTransport {
    fn drop(&mut self) {
        self.close();
    }
}

fn gone() -> io::Error {
    io::Error::new(
        io::ErrorKind::BrokenPipe,
        "the other end of the memory transport is closed",
    )
}

impl Transport for MemoryTransport {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        let mut pipe = self.tx.pipe.lock().unwrap_or_else(|e| e.into_inner());
        if pipe.closed {
            return Err(gone());
        }
        pipe.bytes.extend(bytes);
        self.tx.ready.notify_all();
        Ok(())
    }

    fn read(&mut self, buf: &mut [u8], deadline: Instant) -> io::Result<usize> {
        let mut pipe = self.rx.pipe.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if !pipe.bytes.is_empty() {
                let n = buf.len().min(pipe.bytes.len());
                for (slot, b) in buf.iter_mut().zip(pipe.bytes.drain(..n)) {
                    *slot = b;
                }
                return Ok(n);
            }
            if pipe.closed {
                return Err(gone());
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(0);
            }
            pipe = self
                .rx
                .ready
                .wait_timeout(pipe, deadline - now)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
    }

    fn discard_input(&mut self) -> io::Result<()> {
        self.rx
            .pipe
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .bytes
            .clear();
        Ok(())
    }
}

/// A pseudo-terminal pair: the host opens [`Pty::slave_path`] as a serial port (e.g. with
/// [`SerialTransport`]); [`Pty::into_master`] is the device side.
#[derive(Debug)]
pub struct Pty {
    master: OwnedFd,
    /// Kept open so the master does not see a hang-up between host opens.
    slave: OwnedFd,
    path: PathBuf,
}

impl Pty {
    /// Opens a new pseudo-terminal in raw mode.
    pub fn open() -> io::Result<Pty> {
        let mut master: libc::c_int = -1;
        let mut slave: libc::c_int = -1;
        let mut name = [0 as libc::c_char; 128];
        // SAFETY: `termios` is plain data; `cfmakeraw` fills it; `openpty` writes two fds and a
        // NUL-terminated name of at most 128 bytes into the buffers we pass.
        unsafe {
            let mut t: libc::termios = std::mem::zeroed();
            libc::cfmakeraw(&mut t);
            t.c_cflag |= libc::CLOCAL | libc::CREAD;
            if libc::openpty(
                &mut master,
                &mut slave,
                name.as_mut_ptr(),
                &t,
                std::ptr::null(),
            ) != 0
            {
                return Err(io::Error::last_os_error());
            }
        }
        // SAFETY: openpty succeeded, so both are open fds we now own.
        let (master, slave) =
            unsafe { (OwnedFd::from_raw_fd(master), OwnedFd::from_raw_fd(slave)) };
        // SAFETY: openpty wrote a NUL-terminated string into `name`.
        let path = unsafe { std::ffi::CStr::from_ptr(name.as_ptr()) }
            .to_string_lossy()
            .into_owned();
        Ok(Pty {
            master,
            slave,
            path: PathBuf::from(path),
        })
    }

    /// The path of the slave side (`/dev/pts/N`).
    pub fn slave_path(&self) -> &std::path::Path {
        &self.path
    }

    /// A watch on the line speed the host sets on its end (a duplicate of the slave fd).
    pub fn line_watch(&self) -> io::Result<LineWatch> {
        Ok(LineWatch {
            fd: self.slave.try_clone()?,
        })
    }

    /// The device side as a transport. The slave fd stays open inside it.
    pub fn into_master(self) -> PtyMaster {
        PtyMaster {
            file: File::from(self.master),
            _slave: self.slave,
        }
    }
}

/// The latency timer of the USB serial adapter behind `port` (following symlinks such as
/// `/dev/serial/by-id/...`), from `/sys/bus/usb-serial/devices/NAME/latency_timer`; `None` for a
/// port that is not such an adapter.
pub fn adapter_latency(port: &std::path::Path) -> Option<Duration> {
    let real = std::fs::canonicalize(port).ok()?;
    let name = real.file_name()?;
    let path = std::path::Path::new("/sys/bus/usb-serial/devices")
        .join(name)
        .join("latency_timer");
    let ms: u64 = std::fs::read_to_string(path).ok()?.trim().parse().ok()?;
    Some(Duration::from_millis(ms))
}

/// The line speed of a pseudo-terminal, as its host set it ([`Pty::line_watch`]).
#[derive(Debug)]
pub struct LineWatch {
    fd: OwnedFd,
}

impl LineWatch {
    /// The output speed of the line in baud, `None` where the system cannot say.
    pub fn baud(&self) -> Option<u32> {
        line_baud(self.fd.as_raw_fd())
    }
}

#[cfg(any(target_os = "linux", target_os = "android"))]
fn line_baud(fd: libc::c_int) -> Option<u32> {
    // SAFETY: `termios2` is plain data; TCGETS2 fills it for a terminal fd we own.
    unsafe {
        let mut t: libc::termios2 = std::mem::zeroed();
        if libc::ioctl(fd, libc::TCGETS2, &mut t) != 0 {
            return None;
        }
        Some(t.c_ospeed)
    }
}

#[cfg(not(any(target_os = "linux", target_os = "android")))]
fn line_baud(fd: libc::c_int) -> Option<u32> {
    // SAFETY: `termios` is plain data; tcgetattr fills it for a terminal fd we own.
    unsafe {
        let mut t: libc::termios = std::mem::zeroed();
        if libc::tcgetattr(fd, &mut t) != 0 {
            return None;
        }
        u32::try_from(libc::cfgetospeed(&t)).ok()
    }
}

/// The master (device) side of a [`Pty`].
#[derive(Debug)]
pub struct PtyMaster {
    file: File,
    _slave: OwnedFd,
}

impl Transport for PtyMaster {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.file.write_all(bytes)
    }

    fn read(&mut self, buf: &mut [u8], deadline: Instant) -> io::Result<usize> {
        loop {
            let now = Instant::now();
            if now >= deadline {
                return Ok(0);
            }
            let left = deadline - now;
            let ts = libc::timespec {
                tv_sec: left.as_secs() as libc::time_t,
                tv_nsec: left.subsec_nanos() as libc::c_long,
            };
            let mut pfd = libc::pollfd {
                fd: self.file.as_raw_fd(),
                events: libc::POLLIN,
                revents: 0,
            };
            // SAFETY: one valid pollfd, a valid timespec, no signal mask.
            let r = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
            if r < 0 {
                let e = io::Error::last_os_error();
                if e.kind() == io::ErrorKind::Interrupted {
                    continue;
                }
                return Err(e);
            }
            if r == 0 {
                return Ok(0);
            }
            if pfd.revents & libc::POLLIN != 0 {
                return match self.file.read(buf) {
                    Ok(0) => Err(io::Error::new(
                        io::ErrorKind::UnexpectedEof,
                        "the pseudo-terminal closed",
                    )),
                    r => r,
                };
            }
            return Err(io::Error::new(
                io::ErrorKind::BrokenPipe,
                "the pseudo-terminal hung up",
            ));
        }
    }

    fn discard_input(&mut self) -> io::Result<()> {
        // SAFETY: a valid fd.
        if unsafe { libc::tcflush(self.file.as_raw_fd(), libc::TCIFLUSH) } != 0 {
            return Err(io::Error::last_os_error());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_pair_carries_bytes_both_ways_and_times_out() {
        let (mut a, mut b) = MemoryTransport::pair();
        a.write_all(&[1, 2, 3]).unwrap();
        let mut buf = [0u8; 8];
        let n = b
            .read(&mut buf, Instant::now() + Duration::from_secs(1))
            .unwrap();
        assert_eq!(&buf[..n], &[1, 2, 3]);
        b.write_all(&[9]).unwrap();
        assert_eq!(
            a.read(&mut buf, Instant::now() + Duration::from_secs(1))
                .unwrap(),
            1
        );
        assert_eq!(
            b.read(&mut buf, Instant::now() + Duration::from_millis(5))
                .unwrap(),
            0
        );
        a.write_all(&[4, 5]).unwrap();
        b.discard_input().unwrap();
        assert_eq!(b.read(&mut buf, Instant::now()).unwrap(), 0);
    }

    #[test]
    fn memory_pair_reports_a_closed_end() {
        let (a, mut b) = MemoryTransport::pair();
        drop(a);
        let mut buf = [0u8; 4];
        assert_eq!(
            b.read(&mut buf, Instant::now() + Duration::from_secs(1))
                .unwrap_err()
                .kind(),
            io::ErrorKind::BrokenPipe
        );
        assert!(b.write_all(&[1]).is_err());
    }

    #[test]
    fn pty_carries_bytes_to_a_serial_transport() {
        let pty = Pty::open().unwrap();
        let path = pty.slave_path().to_str().unwrap().to_owned();
        let mut host = SerialTransport::open(&path, 1_000_000).unwrap();
        let mut dev = pty.into_master();
        host.write_all(&[0xFF, 0x00, 0x0A, 0x0D]).unwrap();
        let mut buf = [0u8; 16];
        let mut got = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(2);
        while got.len() < 4 {
            let n = dev.read(&mut buf, deadline).unwrap();
            assert!(n > 0, "timed out");
            got.extend_from_slice(&buf[..n]);
        }
        assert_eq!(
            got,
            [0xFF, 0x00, 0x0A, 0x0D],
            "raw mode: no translation of CR/LF"
        );
        dev.write_all(&[7, 8]).unwrap();
        let mut got = Vec::new();
        while got.len() < 2 {
            let n = host.read(&mut buf, deadline).unwrap();
            assert!(n > 0, "timed out");
            got.extend_from_slice(&buf[..n]);
        }
        assert_eq!(got, [7, 8]);
        drop(dev);
        assert!(
            host.read(&mut buf, Instant::now() + Duration::from_secs(1))
                .is_err(),
            "the master is gone"
        );
    }
}
