//! SIGINT and SIGTERM at seeded random moments of a `simulate` or `reproduce` run: the output
//! folder holds either its old contents or the complete new set (with the old files of other
//! names), and nothing temporary is left beside it.

use std::cell::Cell;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Name (`folder/name` below a folder) and contents of every file in a folder, sorted.
use pvfc_tests::folder_files as snapshot;

use rand_xoshiro::Xoshiro256PlusPlus;
use rand_xoshiro::rand_core::{Rng, SeedableRng};

use pvfc_sim::simulator::{Recording, SimError, run_until_failure};
use pvfc_sim::{LawKind, Overrides, Scenario};
use pvfc_tests::scenario_file as scenario;

/// Runs `args` with `--out out`, sends `signal` after `delay`, waits for the end.
fn interrupt(args: &[&str], out: &Path, signal: &str, delay: Duration) -> Option<i32> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_pvfc"))
        .args(args)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("pvfc starts");
    std::thread::sleep(delay);
    let _ = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status();
    let started = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status.code();
        }
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "pvfc did not stop"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn interrupted_runs_leave_the_old_or_the_complete_new_set() {
    let root = std::env::temp_dir().join(format!("pvfc-interrupt-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    let sim = scenario("paper-simulation.toml");
    // A simulate run of some seconds in this build, and the 19 runs of reproduce.
    let simulate: Vec<&str> = vec![
        "simulate",
        &sim,
        "--controller",
        "passivity",
        "--planner",
        "off",
        "--duration",
        "30",
    ];
    let reproduce: Vec<&str> = vec!["reproduce"];
    let simulate_set = [
        "timeseries.csv",
        "summary.json",
        "state_norm.svg",
        "image.svg",
        "provenance.json",
        "scenarios/paper-simulation.toml",
    ];
    let reproduce_set = [
        "table1.md",
        "table2.md",
        "summary.json",
        "fig10.svg",
        "provenance.json",
        "scenarios/coplanar-square-hybrid.toml",
    ];
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(13);
    let mut outcomes = Vec::new();
    for attempt in 0..6 {
        let (args, set, span_ms) = if attempt < 4 {
            (&simulate, &simulate_set[..], 800)
        } else {
            (&reproduce, &reproduce_set[..], 1500)
        };
        let signal = ["INT", "TERM"][attempt % 2];
        let delay = Duration::from_millis(rng.next_u64() % span_ms);
        let dir = root.join(format!("try{attempt}"));
        let out = dir.join("out");
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(out.join("summary.json"), "old").unwrap();
        std::fs::write(out.join("mine.txt"), "keep").unwrap();
        let old = snapshot(&out);
        let code = interrupt(args, &out, signal, delay);
        let now = snapshot(&out);
        let names: Vec<&str> = now.iter().map(|(n, _)| n.as_str()).collect();
        let complete = set.iter().all(|f| names.contains(f))
            && names.contains(&"mine.txt")
            && std::fs::read(out.join("summary.json")).unwrap() != b"old";
        assert!(
            now == old || complete,
            "try {attempt} (SIG{signal} after {delay:?}, exit {code:?}): {names:?}"
        );
        if now == old {
            assert_ne!(code, Some(0), "unchanged folder but success");
        }
        let beside: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(beside, ["out"], "try {attempt}: left beside the folder");
        outcomes.push((signal, delay, code, now == old));
    }
    eprintln!("(signal, delay, exit code, unchanged): {outcomes:?}");
    // The seeded delays interrupt at least one run mid-way.
    assert!(outcomes.iter().any(|o| o.3), "{outcomes:?}");
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn sighup_stops_a_run_and_leaves_nothing_behind() {
    // A closed terminal sends SIGHUP: the run stops as for SIGINT (exit 128 + 1), the
    // output folder is as it was and its staging folder (the streamed CSV) is removed.
    let root = std::env::temp_dir().join(format!("pvfc-hup-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let out = root.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("mine.txt"), "keep").unwrap();
    let old = snapshot(&out);
    let sim = scenario("paper-simulation.toml");
    let args = [
        "simulate",
        sim.as_str(),
        "--controller",
        "passivity",
        "--duration",
        "600",
    ];
    let code = interrupt(&args, &out, "HUP", Duration::from_millis(700));
    assert_eq!(code, Some(129));
    assert_eq!(snapshot(&out), old);
    let beside: Vec<_> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(beside, ["out"], "left beside the folder");
    std::fs::remove_dir_all(&root).unwrap();
}

/// The run's `stop` is asked during the receding-horizon law's initial solve, not only
/// between periods: a stop that says so at its third question ends a one-period run
/// (whose start, on the fixed 1 s horizon, takes some iterations) at `t = 0`. Before the
/// solver asked, the run asked once, before its only period, and finished.
#[test]
fn a_run_is_stopped_within_its_initial_solve() {
    let text = std::fs::read_to_string(scenario("paper-simulation.toml"))
        .unwrap()
        .replace("alpha = 10.0", "alpha = 0.0");
    assert!(text.contains("alpha = 0.0"));
    let o = Overrides {
        law: Some(LawKind::Rhc),
        planner: Some(false),
        horizon: Some(1.0),
        duration: Some(0.002),
        ..Overrides::default()
    };
    let sc = Scenario::from_toml(&text, "alpha0.toml", &o).unwrap();
    assert_eq!(sc.steps(), 1);
    let asked = Cell::new(0);
    let stop = || {
        asked.set(asked.get() + 1);
        asked.get() >= 3
    };
    match run_until_failure(&sc, Recording::summary_only(&stop), &mut |_| {}) {
        Err(SimError::Interrupted { time }) => assert_eq!(time, 0.0),
        Ok(_) => panic!("not stopped: the run finished"),
        Err(e) => panic!("not stopped: {e}"),
    }
    assert_eq!(asked.get(), 3);
    // Never saying so, the same run finishes, having asked many times.
    let never = Cell::new(0);
    let count = || {
        never.set(never.get() + 1);
        false
    };
    let run = run_until_failure(&sc, Recording::summary_only(&count), &mut |_| {}).unwrap();
    assert!(run.failure.is_none());
    assert!(never.get() > 3, "asked {} times", never.get());
}
