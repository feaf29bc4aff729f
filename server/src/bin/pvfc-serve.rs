//! `pvfc-serve SCENARIO.toml [--listen ADDR] [--once] [--idle-timeout S]`: the scenario's
//! control loop as a TCP service (see the `pvfc_server` crate documentation for the
//! protocol).
//!
//! Prints `listening on ADDR` (the bound address) on stdout once it accepts clients, and a
//! line per connection on stderr. Exits 0 when stopped by SIGINT or SIGTERM, or with
//! `--once` after its first client; 2 for a rejected command line or scenario; 1 when the
//! address cannot be bound or the listener fails. A second SIGINT while it stops ends it at
//! once (exit 1).

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

use clap::Parser;

use pvfc_server::{BindError, Connection, End, Limits, Server};
use pvfc_sim::{Overrides, Scenario};

/// The control loop of a scenario file as a TCP service: one JSON request per line, one
/// JSON reply per line, one client at a time, a fresh loop for each.
#[derive(Parser)]
#[command(name = "pvfc-serve", version)]
struct Args {
    /// The scenario file (as `pvfc simulate` reads it).
    scenario: PathBuf,
    /// The address to listen on (port 0: any free port; the line `listening on ADDR` says
    /// which).
    #[arg(long, default_value = "127.0.0.1:7878")]
    listen: String,
    /// Exit after the first client's connection ends.
    #[arg(long)]
    once: bool,
    /// Seconds a client may take to send a complete request line (from the connection or
    /// the previous reply) before the server closes the connection.
    #[arg(long, default_value_t = pvfc_server::IDLE_TIMEOUT.as_secs_f64(), value_parser = seconds)]
    idle_timeout: f64,
}

/// A timeout: a finite number of seconds above 0 and at most a day.
fn seconds(text: &str) -> Result<f64, String> {
    let s: f64 = text
        .parse()
        .map_err(|_| format!("{text:?} is not a number of seconds"))?;
    if s.is_finite() && s > 0.0 && s <= 86_400.0 {
        Ok(s)
    } else {
        Err(format!("{text}: must be above 0 and at most 86400 (a day)"))
    }
}

/// A line on stderr; a failed write (no stderr) is ignored.
fn say(line: std::fmt::Arguments) {
    let _ = writeln!(std::io::stderr(), "pvfc-serve: {line}");
}

fn main() -> ExitCode {
    let args = match Args::try_parse() {
        Ok(a) => a,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    let scenario = match Scenario::load(&args.scenario, &Overrides::default()) {
        Ok(s) => s,
        Err(e) => {
            say(format_args!("{e}"));
            return ExitCode::from(2);
        }
    };
    for w in &scenario.warnings {
        say(format_args!("warning: {w}"));
    }
    let limits = Limits {
        idle_timeout: Duration::from_secs_f64(args.idle_timeout),
        ..Limits::default()
    };
    let signal = Arc::new(AtomicUsize::new(0));
    let signalled = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // A second signal while stopping ends the program at once (the first handler sees
        // the flag the second sets). Without the handlers a signal still ends it, only
        // without telling the client.
        let _ = signal_hook::flag::register_conditional_shutdown(sig, 1, Arc::clone(&signalled));
        let _ = signal_hook::flag::register(sig, Arc::clone(&signalled));
        let _ = signal_hook::flag::register_usize(sig, Arc::clone(&signal), sig as usize);
    }
    let server = match Server::bind(&args.listen, scenario, limits) {
        Ok(s) => s,
        Err(e @ BindError::Loop(_)) => {
            say(format_args!("{e}"));
            return ExitCode::from(2);
        }
        Err(e) => {
            say(format_args!("{}: {e}", args.listen));
            return ExitCode::from(1);
        }
    };
    let addr = match server.local_addr() {
        Ok(a) => a,
        Err(e) => {
            say(format_args!("cannot read the bound address: {e}"));
            return ExitCode::from(1);
        }
    };
    {
        let mut stdout = std::io::stdout().lock();
        let _ = writeln!(stdout, "listening on {addr}");
        let _ = stdout.flush();
    }
    let stop = || signal.load(Ordering::Relaxed) != 0;
    let mut report = |c: &Connection| {
        let peer = c
            .peer
            .map_or_else(|| "a client".to_owned(), |p| p.to_string());
        let how = match &c.end {
            End::Closed => "closed by the client".to_owned(),
            End::Refused(kind) => format!("closed after a refusal ({kind})"),
            End::Stopped => "closed: the server is stopping".to_owned(),
            End::Unread => format!(
                "closed: a reply could not be written within {} s (the client reads no replies)",
                args.idle_timeout
            ),
            End::Io(e) => format!("ended: {e}"),
        };
        say(format_args!("{peer}: {} requests, {how}", c.requests));
    };
    if let Err(e) = server.serve(args.once, &stop, &mut report) {
        say(format_args!("the listener failed: {e}"));
        return ExitCode::from(1);
    }
    match signal.load(Ordering::Relaxed) {
        0 => {}
        sig => say(format_args!(
            "stopped by {}",
            if sig as i32 == signal_hook::consts::SIGINT {
                "SIGINT"
            } else {
                "SIGTERM"
            }
        )),
    }
    ExitCode::SUCCESS
}
