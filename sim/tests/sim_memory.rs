//! A long run's peak resident memory does not grow with its duration: `pvfc simulate`
//! streams the time series to disk and keeps at most a fixed number of samples for its
//! figures. Peak memory is the child's `VmHWM` (Linux), read from /proc while it runs; the
//! test is skipped where that does not exist. Nothing here is timed.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

/// Runs `pvfc simulate` for `duration` seconds of the paper's simulation and returns the
/// peak resident memory in kB seen while it ran.
fn peak_kb(duration: &str, out: &std::path::Path) -> Option<u64> {
    let scenario =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper-simulation.toml");
    let mut child = Command::new(env!("CARGO_BIN_EXE_pvfc"))
        .arg("simulate")
        .arg(&scenario)
        .args([
            "--controller",
            "passivity",
            "--planner",
            "off",
            "--duration",
            duration,
        ])
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("pvfc starts");
    let status = format!("/proc/{}/status", child.id());
    let mut peak = None;
    loop {
        // VmHWM only grows; the last reading before the exit is the peak of the run up to
        // there (what follows is writing the bounded figures and the summary).
        if let Ok(s) = std::fs::read_to_string(&status)
            && let Some(kb) = s
                .lines()
                .find_map(|l| l.strip_prefix("VmHWM:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        {
            peak = Some(kb);
        }
        if let Some(st) = child.try_wait().unwrap() {
            assert!(st.success(), "pvfc simulate --duration {duration} failed");
            return peak;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn peak_memory_is_independent_of_the_duration() {
    if !std::path::Path::new("/proc/self/status").exists() {
        eprintln!("skipped: needs /proc");
        return;
    }
    let root = std::env::temp_dir().join(format!("pvfc-memory-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    // 10 s is 5000 periods, exactly the samples kept for figures; 120 s is 60000 periods,
    // which held ~120 MB when every period was kept in memory and the CSV built as a string.
    let short = peak_kb("10", &root.join("short")).expect("VmHWM readable");
    let long = peak_kb("120", &root.join("long")).expect("VmHWM readable");
    let csv = std::fs::metadata(root.join("long/timeseries.csv"))
        .unwrap()
        .len();
    eprintln!(
        "peak resident memory: 10 s run {short} kB, 120 s run {long} kB; long CSV {csv} bytes"
    );
    std::fs::remove_dir_all(&root).unwrap();
    assert!(csv > 50_000_000, "the long run wrote its whole time series");
    assert!(
        long <= short + short / 10 + 2048,
        "peak grew with the duration: {short} kB -> {long} kB"
    );
    assert!(long < 64 * 1024, "{long} kB");
}
