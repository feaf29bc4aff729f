//! What the socket costs: the paper's closed loop run `RUNS` times in-process (the time of
//! `VisualFeedbackLoop::step`) and `RUNS` times over loopback TCP against a
//! `pvfc_server::Server` on another thread (the time from writing a `step` request to
//! having parsed its reply, the client's JSON included), each run a fresh loop of the
//! scenario's 750 periods. Prints the median, the 90th percentile and the largest of each.
//!
//! ```text
//! cargo run --release -p pvfc-server --example round_trip [-- RUNS]
//! ```

use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use pvfc::camera::Features;
use pvfc::se3::{self, Twist};
use pvfc_server::{Limits, Server};
use pvfc_sim::control::visual_loop;
use pvfc_sim::{Overrides, Scenario};

/// Prints the statistics of `(microseconds, period of its run)` samples.
fn summary(name: &str, samples: &mut [(f64, usize)]) {
    samples.sort_by(|a, b| a.0.total_cmp(&b.0));
    let at = |q: f64| samples[((samples.len() - 1) as f64 * q).round() as usize];
    let (largest, k) = at(1.0);
    println!(
        "{name:>10}: {} periods, median {:.1} us, 90th percentile {:.1} us, largest {:.1} us \
         (period {k} of its run)",
        samples.len(),
        at(0.5).0,
        at(0.9).0,
        largest,
    );
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let runs: usize = match std::env::args().nth(1) {
        Some(a) => a.parse()?,
        None => 4,
    };
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/paper-simulation.toml"
    );
    let sc = Scenario::load(path.as_ref(), &Overrides::default())?;
    let dt = sc.dt;

    let mut local = Vec::new();
    for _ in 0..runs {
        let mut lp = visual_loop(&sc)?;
        let mut g_co = sc.g_co0;
        for k in 0..sc.steps() {
            let f = sc.camera.project(&g_co);
            let t0 = Instant::now();
            let out = lp.step(k as f64 * dt, &f)?;
            local.push((t0.elapsed().as_secs_f64() * 1e6, k));
            g_co = se3::exp(&(-out.v_wc * dt)).compose(&g_co);
        }
    }

    let server = Server::bind("127.0.0.1:0", sc.clone(), Limits::default())?;
    let addr = server.local_addr()?;
    let mut socket = Vec::new();
    let done = AtomicBool::new(false);
    std::thread::scope(|s| -> Result<(), Box<dyn std::error::Error>> {
        let served = s.spawn(|| server.serve(false, &|| done.load(Ordering::Relaxed), &mut |_| {}));
        for _ in 0..runs {
            let stream = TcpStream::connect(addr)?;
            stream.set_nodelay(true)?;
            let mut reader = BufReader::new(stream.try_clone()?);
            let mut writer = stream;
            let mut g_co = sc.g_co0;
            let mut line = String::new();
            for k in 0..sc.steps() {
                let f: Features = sc.camera.project(&g_co);
                let t0 = Instant::now();
                let request =
                    serde_json::json!({"step": {"t": k as f64 * dt, "features": f.as_slice()}});
                let mut bytes = serde_json::to_vec(&request)?;
                bytes.push(b'\n');
                writer.write_all(&bytes)?;
                line.clear();
                reader.read_line(&mut line)?;
                let reply: serde_json::Value = serde_json::from_str(&line)?;
                let v: Vec<f64> = reply["ok"]["v_wc"]
                    .as_array()
                    .ok_or_else(|| format!("period {k}: {line}"))?
                    .iter()
                    .filter_map(serde_json::Value::as_f64)
                    .collect();
                socket.push((t0.elapsed().as_secs_f64() * 1e6, k));
                let v_wc = Twist::from_column_slice(&v);
                g_co = se3::exp(&(-v_wc * dt)).compose(&g_co);
            }
        }
        done.store(true, Ordering::Relaxed);
        served.join().map_err(|_| "the server thread failed")??;
        Ok(())
    })?;
    summary("in-process", &mut local);
    summary("over TCP", &mut socket);
    Ok(())
}
