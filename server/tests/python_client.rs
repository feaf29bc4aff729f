//! `server/examples/client.py`, the standard-library Python client, runs the paper's
//! closed loop against the server: every velocity it was sent is the in-process loop's for
//! the image it sent, to the bit; its own camera model (projection and motion) is the
//! library's to rounding; and its camera reaches the goal. Skipped, with a note, where no
//! `python3` is on PATH.

mod common;

use std::process::Command;

use common::*;
use pvfc::camera::Features;
use pvfc::se3;
use serde_json::Value;

#[test]
fn the_python_client_runs_the_papers_loop_as_the_in_process_loop() {
    let client = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/client.py");
    if Command::new("python3").arg("--version").output().is_err() {
        eprintln!("note: no python3 on PATH: {client} was not run");
        return;
    }
    let server = Serve::paper(&[]);
    let out = Command::new("python3")
        .arg(client)
        .arg(server.addr.to_string())
        .arg("--json")
        .output()
        .expect("python3 runs");
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(
        out.status.success(),
        "client.py failed: {}\n{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l:?}: {e}")))
        .collect();
    let sc = paper();
    let (periods, last) = lines.split_at(lines.len() - 1);
    assert_eq!(periods.len(), sc.steps());
    assert_eq!(last[0]["periods"].as_u64(), Some(750));

    let mut lp = twin(&sc);
    let mut g_co = sc.g_co0;
    let mut worst = 0.0f64;
    for (k, line) in periods.iter().enumerate() {
        assert_eq!(line["k"].as_u64(), Some(k as u64));
        let t = line["t"].as_f64().unwrap();
        assert_eq!(t.to_bits(), (k as f64 * sc.dt).to_bits(), "t at {k}");
        let features = numbers(&line["features"]);
        let out = lp
            .step(t, &Features::from_slice(&features).unwrap())
            .expect("the in-process period");
        assert_eq!(
            bits(&numbers(&line["v_wc"])),
            bits(out.v_wc.as_slice()),
            "{k}"
        );
        // The client's image is the library's projection of the library's motion.
        let rust = sc.camera.project(&g_co);
        for (a, b) in features.iter().zip(rust.iter()) {
            worst = worst.max((a - b).abs());
        }
        g_co = se3::exp(&(-out.v_wc * sc.dt)).compose(&g_co);
    }
    assert!(
        worst < 1e-9,
        "the client's image is {worst} px off the library's"
    );
    let error = last[0]["position_error"].as_f64().unwrap();
    assert!(
        error < 1e-3,
        "the client's camera ended {error} m from the goal"
    );
    let rust = sc.g_cd_f.inverse_compose(&g_co).p.norm();
    assert!(
        (error - rust).abs() < 1e-9,
        "{error} m, the library's {rust} m"
    );
}
