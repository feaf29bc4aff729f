//! The TCP side: one client at a time, each with a fresh [`Session`], every read and write
//! bounded in size and time.

use std::io::{self, ErrorKind as IoKind, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream, ToSocketAddrs};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::{Duration, Instant};

use pvfc_sim::{Scenario, SimError};

use crate::protocol::ErrorKind;
use crate::session::{Info, Session, closing};

/// The longest request line by default: 1 MiB, far above any request (a command of 16
/// points is under 1 KiB).
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// How long the server waits by default for a complete request line before it closes the
/// connection: the client that never sends, or sends a byte a minute, holds the server
/// (which serves one client at a time) no longer than this.
pub const IDLE_TIMEOUT: Duration = Duration::from_secs(60);

/// How often a blocked accept or read looks at the stop flag and the deadline.
const POLL: Duration = Duration::from_millis(20);

/// Bytes read per system call.
const CHUNK: usize = 64 * 1024;

/// After a refusal that closes a connection the server reads on for at most this long and
/// this many bytes, so that the client's unread request does not reset the connection
/// before the refusal reaches it.
const DRAIN_TIME: Duration = Duration::from_secs(1);
const DRAIN_BYTES: usize = 16 << 20;

/// The bounds a connection is held to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// The longest request line (bytes, without the newline).
    pub max_line_bytes: usize,
    /// How long a complete request line may take, counted from the connection or from the
    /// previous reply; also the longest a reply's write may block.
    pub idle_timeout: Duration,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_line_bytes: MAX_LINE_BYTES,
            idle_timeout: IDLE_TIMEOUT,
        }
    }
}

/// Why a connection ended.
#[derive(Debug)]
pub enum End {
    /// The client closed it between requests.
    Closed,
    /// The server closed it after a refusal of this kind (too long a line, an incomplete
    /// one, a timeout, an internal error).
    Refused(ErrorKind),
    /// The stop flag was raised; the client was told (`shutdown`).
    Stopped,
    /// A reply could not be written within the idle timeout: the client reads no replies.
    Unread,
    /// Reading or writing failed (the client reset the connection, a write timed out).
    Io(io::Error),
}

/// What one connection did.
#[derive(Debug)]
pub struct Connection {
    /// The client's address.
    pub peer: Option<SocketAddr>,
    /// Requests answered.
    pub requests: u64,
    /// Why it ended.
    pub end: End,
}

/// A scenario's control loop behind a TCP listener.
pub struct Server {
    listener: TcpListener,
    scenario: Scenario,
    info: Info,
    limits: Limits,
}

impl Server {
    /// Binds `addr` for the scenario `scenario`, whose loop is built once here so that a
    /// scenario the loop refuses fails now rather than at the first client.
    pub fn bind(
        addr: impl ToSocketAddrs,
        scenario: Scenario,
        limits: Limits,
    ) -> Result<Self, BindError> {
        let info = Info::new(&scenario, &limits);
        Session::new(&scenario, &info).map_err(BindError::Loop)?;
        let listener = TcpListener::bind(addr).map_err(BindError::Io)?;
        // Accept polls, so that the stop flag is seen while no client comes.
        listener.set_nonblocking(true).map_err(BindError::Io)?;
        Ok(Self {
            listener,
            scenario,
            info,
            limits,
        })
    }

    /// The bound address (the port the system chose for port 0).
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.listener.local_addr()
    }

    /// What `{"info": null}` answers.
    pub fn info(&self) -> &Info {
        &self.info
    }

    /// Serves one client at a time until `stop` says so (checked every 20 ms while waiting,
    /// and during a long initial solve), or, with `once`, until the first client's
    /// connection ends. Each connection's end is passed to `report`. Fails only when the
    /// listener does.
    pub fn serve(
        &self,
        once: bool,
        stop: &dyn Fn() -> bool,
        report: &mut dyn FnMut(&Connection),
    ) -> io::Result<()> {
        while !stop() {
            let stream = match self.listener.accept() {
                Ok((stream, _)) => stream,
                Err(e) if e.kind() == IoKind::WouldBlock || e.kind() == IoKind::Interrupted => {
                    std::thread::sleep(POLL);
                    continue;
                }
                // A connection that went away before it was accepted, or the process's
                // file limit: not the listener's end.
                Err(e) if transient(&e) => {
                    std::thread::sleep(POLL);
                    continue;
                }
                Err(e) => return Err(e),
            };
            let connection = self.connection(stream, stop);
            report(&connection);
            if once {
                break;
            }
        }
        Ok(())
    }

    /// Serves one connection to its end.
    pub fn connection(&self, stream: TcpStream, stop: &dyn Fn() -> bool) -> Connection {
        let peer = stream.peer_addr().ok();
        let mut requests = 0;
        let end = match self.setup(&stream) {
            Ok(()) => self.exchange(&stream, stop, &mut requests),
            Err(e) => End::Io(e),
        };
        Connection {
            peer,
            requests,
            end,
        }
    }

    fn setup(&self, stream: &TcpStream) -> io::Result<()> {
        stream.set_nonblocking(false)?;
        // Replies are small and the client waits for each: no Nagle delay.
        stream.set_nodelay(true)?;
        // Reads and writes wait in slices of POLL, so that the stop flag is seen while a
        // client sends nothing or reads nothing.
        stream.set_read_timeout(Some(POLL))?;
        stream.set_write_timeout(Some(POLL))
    }

    /// Reads lines and answers them until the connection ends.
    fn exchange(&self, stream: &TcpStream, stop: &dyn Fn() -> bool, requests: &mut u64) -> End {
        let mut session = match Session::new(&self.scenario, &self.info) {
            Ok(s) => s,
            // Built once in `bind`, and built the same way again: not expected.
            Err(e) => return self.refuse(stream, stop, ErrorKind::Internal, loop_failed(&e)),
        };
        let max = self.limits.max_line_bytes;
        let mut pending: Vec<u8> = Vec::with_capacity(CHUNK);
        // Bytes of `pending` already searched for a newline.
        let mut scanned = 0;
        let mut out: Vec<u8> = Vec::with_capacity(4096);
        let mut chunk = vec![0u8; CHUNK];
        let mut deadline = Instant::now() + self.limits.idle_timeout;
        loop {
            // Every complete line in what has arrived, in order; `start` is where the next
            // begins. The answered lines are dropped together after the last, so that many
            // short pipelined lines do not move the rest of the buffer once each.
            let mut start = 0;
            while let Some(at) = pending[scanned..].iter().position(|&b| b == b'\n') {
                if stop() {
                    return self.stopped(stream);
                }
                let end = scanned + at;
                if end - start > max {
                    return self.refuse(stream, stop, ErrorKind::LineTooLong, too_long(max));
                }
                let mut line = &pending[start..end];
                if let [rest @ .., b'\r'] = line {
                    line = rest;
                }
                out.clear();
                let answered = catch_unwind(AssertUnwindSafe(|| {
                    session.handle(line, stop, &mut out);
                }));
                if answered.is_err() {
                    return self.refuse(
                        stream,
                        stop,
                        ErrorKind::Internal,
                        "the server failed on this request (a bug; it was logged): closing \
                         the connection"
                            .to_owned(),
                    );
                }
                if let Err(end) = self.send(stream, &out, stop) {
                    return end;
                }
                *requests += 1;
                start = end + 1;
                scanned = start;
                deadline = Instant::now() + self.limits.idle_timeout;
            }
            pending.drain(..start);
            scanned = pending.len();
            if pending.len() > max {
                return self.refuse(stream, stop, ErrorKind::LineTooLong, too_long(max));
            }
            if stop() {
                return self.stopped(stream);
            }
            if Instant::now() >= deadline {
                let message = format!(
                    "no complete request line within {} s: closing the connection",
                    self.limits.idle_timeout.as_secs_f64()
                );
                return self.refuse(stream, stop, ErrorKind::Timeout, message);
            }
            match (&*stream).read(&mut chunk) {
                Ok(0) if pending.is_empty() => return End::Closed,
                Ok(0) => {
                    let message = format!(
                        "the connection ended in the middle of a line ({} bytes with no \
                         newline): the line is not run",
                        pending.len()
                    );
                    return self.refuse(stream, stop, ErrorKind::IncompleteLine, message);
                }
                Ok(n) => pending.extend_from_slice(&chunk[..n]),
                Err(e) if waiting(&e) => {}
                Err(e) => return End::Io(e),
            }
        }
    }

    /// Writes a reply whole, within the idle timeout: [`End::Unread`] past it (the client
    /// reads no replies), [`End::Stopped`] if the stop flag is raised meanwhile.
    fn send(
        &self,
        stream: &TcpStream,
        mut bytes: &[u8],
        stop: &dyn Fn() -> bool,
    ) -> Result<(), End> {
        let until = Instant::now() + self.limits.idle_timeout;
        while !bytes.is_empty() {
            match (&*stream).write(bytes) {
                Ok(0) => return Err(End::Io(IoKind::WriteZero.into())),
                Ok(n) => bytes = &bytes[n..],
                Err(e) if waiting(&e) => {
                    if stop() {
                        return Err(End::Stopped);
                    }
                    if Instant::now() >= until {
                        return Err(End::Unread);
                    }
                }
                Err(e) => return Err(End::Io(e)),
            }
        }
        Ok(())
    }

    /// Tells the client why the connection ends, then closes it.
    fn refuse(
        &self,
        stream: &TcpStream,
        stop: &dyn Fn() -> bool,
        kind: ErrorKind,
        message: String,
    ) -> End {
        let mut out = Vec::new();
        closing(&mut out, kind, message);
        // The client may be gone (an incomplete line's end), or reads nothing (the write
        // waits one POLL): nothing more to do then.
        let _ = (&*stream).write_all(&out);
        linger(stream, stop);
        End::Refused(kind)
    }

    fn stopped(&self, stream: &TcpStream) -> End {
        let mut out = Vec::new();
        closing(
            &mut out,
            ErrorKind::Shutdown,
            "the server is stopping: closing the connection".to_owned(),
        );
        let _ = (&*stream).write_all(&out);
        let _ = stream.shutdown(Shutdown::Both);
        End::Stopped
    }
}

/// A reason `bind` refused.
#[derive(Debug)]
pub enum BindError {
    /// The scenario's loop could not be built.
    Loop(SimError),
    /// The address could not be bound.
    Io(io::Error),
}

impl std::fmt::Display for BindError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BindError::Loop(e) => f.write_str(&loop_failed(e)),
            BindError::Io(e) => write!(f, "cannot listen: {e}"),
        }
    }
}

impl std::error::Error for BindError {}

fn loop_failed(e: &SimError) -> String {
    format!("the scenario's control loop cannot be built: {e}")
}

fn too_long(max: usize) -> String {
    format!("a request line is at most {max} bytes; this one is longer: closing the connection")
}

/// A read that timed out (the poll) or was interrupted: read again.
fn waiting(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        IoKind::WouldBlock | IoKind::TimedOut | IoKind::Interrupted
    )
}

/// An accept failure that leaves the listener usable.
fn transient(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        IoKind::ConnectionAborted | IoKind::ConnectionReset | IoKind::TimedOut
    ) || matches!(e.raw_os_error(), Some(23 | 24)) // ENFILE, EMFILE
}

/// Ends the connection after a refusal: no more writes, and what the client still sends is
/// read and dropped (at most [`DRAIN_BYTES`] for [`DRAIN_TIME`], or until the stop flag), so that its unread bytes
/// do not turn the close into a reset that could discard the refusal before it is read.
fn linger(stream: &TcpStream, stop: &dyn Fn() -> bool) {
    if stream.shutdown(Shutdown::Write).is_err() {
        return;
    }
    let until = Instant::now() + DRAIN_TIME;
    let mut sink = [0u8; 8192];
    let mut drained = 0;
    while Instant::now() < until && drained < DRAIN_BYTES && !stop() {
        match (&*stream).read(&mut sink) {
            Ok(0) => break,
            Ok(n) => drained += n,
            Err(e) if waiting(&e) => {}
            Err(_) => break,
        }
    }
}
