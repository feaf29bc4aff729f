//! What the tests share: the server program spawned on a free port, a line client, and the
//! in-process loop the replies are checked against.

#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpStream};
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use pvfc::controller::VisualFeedbackLoop;
use pvfc::se3::{Pose, Twist};
use pvfc_sim::control::{Law, visual_loop};
use pvfc_sim::{Overrides, Scenario};
use serde_json::Value;

/// The paper's Section 4 scenario file.
pub fn paper_path() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/paper-simulation.toml"
    ))
}

/// The paper's scenario, as the server loads it.
pub fn paper() -> Scenario {
    Scenario::load(&paper_path(), &Overrides::default()).expect("the paper's scenario")
}

/// The loop the server builds for each client, built here in-process.
pub fn twin(sc: &Scenario) -> VisualFeedbackLoop<Law> {
    visual_loop(sc).expect("the paper's loop")
}

/// A running `pvfc-serve`, killed when dropped.
pub struct Serve {
    pub child: Child,
    pub addr: SocketAddr,
}

impl Serve {
    /// `pvfc-serve paper-simulation.toml --listen 127.0.0.1:0 ARGS`, once it listens.
    pub fn paper(args: &[&str]) -> Self {
        Self::start(&paper_path(), args)
    }

    pub fn start(scenario: &std::path::Path, args: &[&str]) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_pvfc-serve"))
            .arg(scenario)
            .args(["--listen", "127.0.0.1:0"])
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("pvfc-serve starts");
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .expect("pvfc-serve's first line");
        let addr = line
            .strip_prefix("listening on ")
            .and_then(|a| a.trim().parse().ok())
            .unwrap_or_else(|| panic!("first line {line:?}, not `listening on ADDR`"));
        Self { child, addr }
    }

    pub fn connect(&self) -> Client {
        Client::connect(self.addr)
    }

    /// Waits for the program to exit, at most `limit`.
    pub fn wait(&mut self, limit: Duration) -> ExitStatus {
        let until = Instant::now() + limit;
        loop {
            if let Some(status) = self.child.try_wait().expect("try_wait") {
                return status;
            }
            assert!(
                Instant::now() < until,
                "pvfc-serve still runs after {limit:?}"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Its stderr, once it exited.
    pub fn stderr(&mut self) -> String {
        let mut text = String::new();
        if let Some(mut e) = self.child.stderr.take() {
            e.read_to_string(&mut text).expect("stderr");
        }
        text
    }

    /// Sends a signal by name (`INT`, `TERM`) with `kill`.
    pub fn signal(&self, name: &str) {
        let ok = Command::new("kill")
            .arg(format!("-{name}"))
            .arg(self.child.id().to_string())
            .status()
            .expect("kill runs")
            .success();
        assert!(ok, "kill -{name} failed");
    }
}

impl Drop for Serve {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One connection, a line at a time.
pub struct Client {
    pub reader: BufReader<TcpStream>,
    pub stream: TcpStream,
}

impl Client {
    pub fn connect(addr: SocketAddr) -> Self {
        let stream = TcpStream::connect(addr).expect("connect");
        stream
            .set_read_timeout(Some(Duration::from_secs(20)))
            .unwrap();
        stream.set_nodelay(true).unwrap();
        Self {
            reader: BufReader::new(stream.try_clone().unwrap()),
            stream,
        }
    }

    /// Sends raw bytes.
    pub fn send(&mut self, bytes: &[u8]) {
        self.stream.write_all(bytes).expect("send");
    }

    /// The next reply line, parsed (`None` at the end of the connection).
    pub fn reply(&mut self) -> Option<Value> {
        let mut line = String::new();
        let n = self.reader.read_line(&mut line).expect("a reply line");
        if n == 0 {
            return None;
        }
        assert!(
            line.ends_with('\n'),
            "a reply without its newline: {line:?}"
        );
        assert_eq!(line.matches('\n').count(), 1);
        Some(serde_json::from_str(&line).unwrap_or_else(|e| panic!("reply {line:?}: {e}")))
    }

    /// One request line and its reply.
    pub fn ask(&mut self, request: &str) -> Value {
        self.send(format!("{request}\n").as_bytes());
        self.reply()
            .expect("a reply, not the end of the connection")
    }

    /// The `ok` of a reply, which must not be an error.
    pub fn ok(&mut self, request: &str) -> Value {
        let reply = self.ask(request);
        match reply.get("ok") {
            Some(ok) if reply.as_object().unwrap().len() == 1 => ok.clone(),
            _ => panic!("{request} -> {reply}"),
        }
    }

    /// The `(kind, message)` of an error reply.
    pub fn error(&mut self, request: &str) -> (String, String) {
        let reply = self.ask(request);
        error_of(&reply).unwrap_or_else(|| panic!("{request} -> {reply}, not an error"))
    }

    /// Whether the server closed the connection (no more bytes).
    pub fn closed(&mut self) -> bool {
        let mut rest = Vec::new();
        matches!(self.reader.read_to_end(&mut rest), Ok(0))
    }

    pub fn half_close(&self) {
        self.stream.shutdown(Shutdown::Write).unwrap();
    }
}

/// The `(kind, message)` of an error reply.
pub fn error_of(reply: &Value) -> Option<(String, String)> {
    let e = reply.get("error")?;
    assert_eq!(reply.as_object().unwrap().len(), 1, "{reply}");
    assert_eq!(e.as_object().unwrap().len(), 2, "{reply}");
    Some((
        e["kind"].as_str().unwrap().to_owned(),
        e["message"].as_str().unwrap().to_owned(),
    ))
}

/// The values of a JSON array of numbers.
pub fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("{v} is not an array"))
        .iter()
        .map(|x| x.as_f64().unwrap_or_else(|| panic!("{x} is not a number")))
        .collect()
}

/// The bits of a vector of numbers, for comparisons to the bit.
pub fn bits(values: &[f64]) -> Vec<u64> {
    values.iter().map(|x| x.to_bits()).collect()
}

/// A reply's pose `{"r": [[3] x 3], "p": [3]}`.
pub fn pose_of(v: &Value) -> Pose {
    let rows: Vec<Vec<f64>> = v["r"].as_array().unwrap().iter().map(numbers).collect();
    let p = numbers(&v["p"]);
    let mut g = Pose::identity();
    for (i, row) in rows.iter().enumerate() {
        for (j, x) in row.iter().enumerate() {
            g.r[(i, j)] = *x;
        }
        g.p[i] = p[i];
    }
    g
}

/// A pose as a request's matrix form.
pub fn pose_json(g: &Pose) -> String {
    let row = |i: usize| [g.r[(i, 0)], g.r[(i, 1)], g.r[(i, 2)]];
    serde_json::json!({"r": [row(0), row(1), row(2)], "p": [g.p[0], g.p[1], g.p[2]]}).to_string()
}

/// `{"step": {"t": t, "features": f}}` (or another period request's name).
pub fn period(name: &str, t: f64, features: &[f64]) -> String {
    serde_json::json!({ name: {"t": t, "features": features} }).to_string()
}

/// `{"commit": {"v_wc": v}}` (or `skip`).
pub fn velocity(name: &str, v: &Twist) -> String {
    serde_json::json!({ name: {"v_wc": v.as_slice()} }).to_string()
}
