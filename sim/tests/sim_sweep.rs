//! `pvfc sweep` and `pvfc assumptions`: the same outputs for one seed whatever the thread
//! count (rayon pools of 1 and 2 threads, byte for byte, wall times aside), failed runs
//! counted and described, rejected draws counted, the `[sweep]` table's errors on one line
//! with the key, the command line's exit codes, and SIGINT leaving the folder unchanged.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use pvfc_sim::output::Files;
use pvfc_sim::sweep::{self, EstimateRange, Outcome, PointJitter, Sweep, SweepError, sweep_files};
use pvfc_sim::{Overrides, Scenario};

fn path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name)
}

/// The paper's simulation shortened to `duration`, with every optional range switched on
/// (estimate errors, target geometry, pixel noise) so that every draw is exercised.
fn noisy_scenario(duration: f64) -> Scenario {
    let o = Overrides {
        duration: Some(duration),
        ..Overrides::default()
    };
    let mut sc = Scenario::load(&path("paper-simulation.toml"), &o).unwrap();
    sc.sensor.noise_std = 0.5;
    let cfg = sc.sweep.as_mut().unwrap();
    cfg.g_ee = Some(EstimateRange {
        position_radius: 0.02,
        rotation_radius: 0.05,
    });
    cfg.points = Some(PointJitter { xy: 0.01, z: 0.02 });
    sc
}

fn in_pool(threads: usize, sc: &Scenario, seed: u64, n: usize) -> Result<Sweep, SweepError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| sweep::sweep(sc, seed, n, &|| false, &|| {}))
}

fn as_map(files: Files) -> BTreeMap<String, Vec<u8>> {
    files.into_iter().collect()
}

#[test]
fn a_sweep_is_the_same_bytes_with_one_and_two_threads() {
    let sc = noisy_scenario(0.1);
    let one = as_map(sweep_files(&in_pool(1, &sc, 7, 6).unwrap()));
    let two = as_map(sweep_files(&in_pool(2, &sc, 7, 6).unwrap()));
    assert_eq!(
        one.keys().collect::<Vec<_>>(),
        [
            "final_error.svg",
            "start_outcome.svg",
            "success_rate.svg",
            "sweep.csv",
            "sweep.json",
            "sweep.md"
        ]
    );
    for (name, bytes) in &one {
        assert!(
            bytes == &two[name],
            "{name} differs between 1 and 2 threads"
        );
    }
    // One row per sample and scheme, plus the header.
    let csv = String::from_utf8(one["sweep.csv"].clone()).unwrap();
    assert_eq!(csv.lines().count(), 1 + 6 * 6);
    // Another seed draws other samples.
    let other = as_map(sweep_files(&in_pool(2, &sc, 8, 6).unwrap()));
    assert_ne!(one["sweep.csv"], other["sweep.csv"]);
}

#[test]
fn samples_do_not_depend_on_the_sample_count() {
    let sc = noisy_scenario(0.1);
    let few = sweep::draw_samples(&sc, 3, 4).unwrap();
    let many = sweep::draw_samples(&sc, 3, 9).unwrap();
    assert_eq!(few.samples[..], many.samples[..4]);
    // The estimate errors and the target geometry were drawn.
    let d = &few.samples[0];
    assert_ne!(d.g_bar0, d.g_co0);
    assert_ne!(d.points[3][2], 0.05);
    assert_ne!(few.samples[0].noise_seed, few.samples[1].noise_seed);
}

#[test]
fn failed_runs_are_counted_and_described() {
    let o = Overrides {
        duration: Some(0.05),
        ..Overrides::default()
    };
    let mut sc = Scenario::load(&path("paper-simulation.toml"), &o).unwrap();
    // |F| is never below this, so every receding-horizon run fails in its first period.
    sc.rhc.divergence_bound = 1e-30;
    let s = in_pool(2, &sc, 1, 3).unwrap();
    for r in s.reports() {
        assert_eq!(r.runs, 3, "{}: no run is dropped", r.scheme);
        if r.law == pvfc_sim::LawKind::Rhc {
            assert_eq!(r.run_failures, 3, "{}", r.scheme);
            assert_eq!(r.outcomes["solver_failure"], 3);
            assert_eq!(r.failures.len(), 3);
            assert!(
                r.failures[0].message.contains("t = 0"),
                "{:?}",
                r.failures[0]
            );
            assert_eq!(r.successes, 0);
            assert_eq!(r.final_position_error.count, 0);
        } else {
            assert_eq!(r.run_failures, 0, "{}", r.scheme);
        }
    }
    let csv = s.csv();
    assert_eq!(csv.matches(",solver_failure,").count(), 9);
    // A failed run's FOV history and stall are not known: empty, not `true` or `false`
    // (`outcome,success,fov_kept,stalled,converged`).
    assert_eq!(csv.matches(",solver_failure,false,,,false,").count(), 9);
    // Outcomes partition the runs.
    for r in s.reports() {
        assert_eq!(r.outcomes.values().sum::<usize>(), r.runs);
        assert!(
            Outcome::ALL
                .iter()
                .all(|o| r.outcomes.contains_key(o.name()))
        );
    }
}

#[test]
fn draws_outside_the_domain_are_redrawn_and_counted() {
    let mut sc = Scenario::load(&path("paper-simulation.toml"), &Overrides::default()).unwrap();
    let g = &mut sc.sweep.as_mut().unwrap().g_co;
    // x up to 0.6 m at 1.35 m: about half the draws put a point beyond f_x = 240 px.
    g.position_max[0] = 0.6;
    let d = sweep::draw_samples(&sc, 5, 40).unwrap();
    assert_eq!(d.samples.len(), 40);
    let rejected: usize = d.rejected.values().sum();
    assert!(rejected > 5, "{:?}", d.rejected);
    assert_eq!(
        rejected,
        d.samples.iter().map(|s| s.draws - 1).sum::<usize>(),
        "every extra draw is a counted rejection"
    );
    assert!(
        d.rejected
            .keys()
            .all(|k| k == "initial.g_co: outside the field of view"),
        "{:?}",
        d.rejected
    );
    // Entirely outside: the sweep refuses, naming the reason.
    let g = &mut sc.sweep.as_mut().unwrap().g_co;
    g.position_min[0] = 2.0;
    g.position_max[0] = 3.0;
    let e = sweep::draw_samples(&sc, 5, 2).unwrap_err().to_string();
    assert!(e.contains("sample 0: no valid draw in 1000"), "{e}");
    assert!(e.contains("outside the field of view: 1000"), "{e}");
}

fn pvfc(args: &[&str]) -> Output {
    pvfc_tests::run(env!("CARGO_BIN_EXE_pvfc"), args)
}

fn scratch(test: &str) -> PathBuf {
    pvfc_tests::scratch("sweep", test)
}

/// Every file of `dir` and its folders (`scenarios/NAME`) by name.
fn folder(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    pvfc_tests::folder_files(dir).into_iter().collect()
}

use pvfc_tests::stderr_text as stderr;

#[test]
fn the_command_writes_the_same_files_with_one_and_two_threads() {
    let dir = scratch("threads");
    let file = path("coplanar-square.toml").display().to_string();
    let mut outs = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.join(format!("t{threads}"));
        let o = pvfc(&[
            "sweep",
            &file,
            "--samples",
            "4",
            "--seed",
            "11",
            "--duration",
            "0.1",
            "--threads",
            threads,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        // Not on a terminal: plain progress lines, the last at 100%.
        let e = stderr(&o);
        let last = e.lines().last().unwrap_or_default();
        assert!(
            last.starts_with("pvfc: coplanar-square: sweep: 100% ("),
            "{e}"
        );
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(stdout.contains("| image/rhc |"), "{stdout}");
        assert!(stdout.contains("samples/s"), "{stdout}");
        let mut files = folder(&out);
        let timing = files.remove("timing.json").expect("timing.json written");
        let timing: serde_json::Value = serde_json::from_slice(&timing).unwrap();
        assert_eq!(timing["threads"], threads.parse::<u64>().unwrap());
        assert!(timing["samples_per_second"].as_f64().unwrap() > 0.0);
        // The command line (with its --threads) is in provenance.json, the rest is the same.
        let provenance = files
            .remove("provenance.json")
            .expect("provenance.json written");
        let provenance: serde_json::Value = serde_json::from_slice(&provenance).unwrap();
        assert_eq!(provenance["command_line"][10], threads);
        outs.push(files);
    }
    // The six results and the copy of the scenario file.
    assert_eq!(outs[0].len(), 7);
    assert!(outs[0]["scenarios/coplanar-square.toml"] == std::fs::read(&file).unwrap());
    // Every bar of the success rates has its number under it.
    let svg = String::from_utf8_lossy(&outs[0]["success_rate.svg"]).into_owned();
    let sweep: serde_json::Value = serde_json::from_slice(&outs[0]["sweep.json"]).unwrap();
    let schemes = sweep["schemes"].as_array().map_or(0, Vec::len);
    assert!(schemes >= 3, "{schemes} schemes");
    for k in 1..=schemes {
        assert!(
            svg.contains(&format!("\n{k}\n</text>")),
            "no tick under bar {k}"
        );
    }
    for (name, bytes) in &outs[0] {
        assert!(
            bytes == &outs[1][name],
            "{name} differs between --threads 1 and 2"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn command_line_and_file_errors_are_one_line_with_exit_2() {
    let dir = scratch("errors");
    let out = dir.join("out");
    let out = out.to_str().unwrap();
    let one_line_2 = |o: &Output, needle: &str| {
        assert_eq!(o.status.code(), Some(2), "{}", stderr(o));
        let e = stderr(o);
        assert_eq!(e.lines().count(), 1, "{e}");
        assert!(e.contains(needle), "{e}");
    };
    let sim = path("paper-simulation.toml").display().to_string();
    let exp = path("paper-experiment.toml").display().to_string();
    one_line_2(
        &pvfc(&["sweep", &exp, "--samples", "2", "--seed", "1", "--out", out]),
        &format!("{exp}: scenario `paper-experiment` has no [sweep] table"),
    );
    one_line_2(
        &pvfc(&["sweep", &sim, "--samples", "0", "--seed", "1", "--out", out]),
        "--samples",
    );
    one_line_2(&pvfc(&["sweep", &sim, "--samples", "3"]), "--seed");
    one_line_2(
        &pvfc(&["assumptions", &exp, "--out", out]),
        "has no [sweep] table",
    );
    assert!(!Path::new(out).exists(), "nothing written on an error");

    // The [sweep] table is checked like every other table.
    let text = std::fs::read_to_string(path("paper-simulation.toml")).unwrap();
    let cases = [
        (
            text.replace("position_tolerance = 0.002", "position_tolerance = -1"),
            "sweep.position_tolerance = -1: must be a finite number > 0",
        ),
        (
            text.replace(
                "position_max = [0.25, 0.35, -1.35]",
                "position_max = [-0.3, 0.35, -1.35]",
            ),
            "sweep.g_co.position_min[0] = -0.25: exceeds sweep.g_co.position_max[0] = -0.3",
        ),
        (
            text.replace(
                "rotation_radius = [0.0, 0.0, 1.5707963267948966]",
                "rotation_radius = [0.0, 0.0, 4.0]",
            ),
            "sweep.g_co.rotation_radius[2] = 4: must be a number from 0 to 3.14",
        ),
        (
            text.replace(
                "laws = [\"passivity\", \"rhc\"]",
                "laws = [\"rhc\", \"rhc\"]",
            ),
            "sweep.laws",
        ),
        (
            text.replace("references = [\"constant\",", "references = [\"planned\","),
            "sweep.references[0]",
        ),
        (
            text.replace("[sweep.g_co]", "[sweep.g_co]\nrotation_scale = 1.0"),
            "unknown field `rotation_scale`",
        ),
        (
            text.replace("alpha = [0.1, 0.3,", "alpha = [-0.1, 0.3,"),
            "sweep.assumptions.alpha[0] = -0.1: must be a finite number > 0",
        ),
        (
            text.replace("alpha = 0.1 },\n]", "alpha = 0.0 },\n]"),
            "sweep.assumptions.combinations[3].alpha = 0: must be a finite number > 0",
        ),
    ];
    for (i, (body, needle)) in cases.iter().enumerate() {
        assert!(body != &text, "case {i} changed nothing");
        let f = dir.join(format!("case{i}.toml"));
        std::fs::write(&f, body).unwrap();
        let o = pvfc(&[
            "sweep",
            f.to_str().unwrap(),
            "--samples",
            "1",
            "--seed",
            "1",
            "--out",
            out,
        ]);
        one_line_2(&o, needle);
        // A file position is given for a value of the file.
        assert!(
            stderr(&o).contains(&format!("case{i}.toml:")),
            "{}",
            stderr(&o)
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_assumption_study_lists_every_variant() {
    let o = Overrides {
        duration: Some(0.05),
        ..Overrides::default()
    };
    let sc = Scenario::load(&path("paper-simulation.toml"), &o).unwrap();
    let plan = pvfc_sim::assumptions::plan(&sc).unwrap();
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| plan.run(&|| false, &|| {}))
            .unwrap()
    };
    let a = run(1);
    assert_eq!(as_map(a.files()), as_map(run(2).files()));
    let table = a.table();
    for needle in [
        "| the paper | - | 10.3159 | 0.5826 | 0.5813 | 0.5799 |",
        "| passivity gain K | I |",
        "| lx = ly [px] | 1200 | not run: target.g_cd: camera.points[0] projects to (240.00,",
        "| combined | gbar(0).p = [0, 0, -1], K = I, alpha = 0.1 |",
        "| rhc.alpha [1/s] | 100 | = |",
        "| initial estimate gbar(0) | p = [0, 0, -1.35]",
        "Model of the receding-horizon rows: `visual_servo` (the paper's)",
    ] {
        assert!(table.contains(needle), "{needle} not in\n{table}");
    }
    let json: serde_json::Value =
        serde_json::from_slice(&as_map(a.files())["assumptions.json"]).unwrap();
    assert_eq!(json["model"], "visual_servo");
}

/// Waits for `child` to exit, at most `limit`.
use pvfc_tests::{sigint, wait_for};

/// A signal before the first sample's runs all finished keeps nothing: the folder is as it
/// was. The runs are 60 s long (seconds each in this build) and the signal comes as soon
/// as the sweep has begun (its staging folder exists), so no sample can have finished.
#[test]
fn sigint_before_a_sample_finished_leaves_the_folder_unchanged() {
    let dir = scratch("sigint");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("sweep.json"), "old").unwrap();
    let before = folder(&out);
    let mut child = Command::new(env!("CARGO_BIN_EXE_pvfc"))
        .args(["sweep", path("paper-simulation.toml").to_str().unwrap()])
        .args(["--samples", "2000", "--seed", "1", "--duration", "60"])
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while std::fs::read_dir(&dir).unwrap().count() < 2 {
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "no staging folder"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    sigint(&child);
    let signalled = Instant::now();
    let status = wait_for(&mut child, Duration::from_secs(60));
    // Well within the time a single run would take.
    assert!(
        signalled.elapsed().as_secs() < 10,
        "{:?}",
        signalled.elapsed()
    );
    assert_eq!(status.code(), Some(130));
    let mut e = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut e).unwrap();
    assert!(
        e.ends_with("pvfc: error: interrupted by SIGINT; the output folder is unchanged\n"),
        "{e}"
    );
    assert_eq!(folder(&out), before);
    let beside: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(beside, ["out"], "nothing left beside the folder");
    let _ = std::fs::remove_dir_all(&dir);
}

/// SIGINT once a tenth of the runs finished: exit 130, and the folder holds the finished
/// prefix of samples, flagged, the same files as a sweep of that many samples.
#[test]
fn sigint_keeps_the_finished_samples_as_a_shorter_sweep_would_write_them() {
    let dir = scratch("sigint-keep");
    let out = dir.join("out");
    let file = path("paper-simulation.toml").display().to_string();
    let args = |samples: &str, out: &Path| {
        let mut a: Vec<String> = ["sweep", &file, "--samples", samples, "--seed", "4"]
            .map(String::from)
            .to_vec();
        a.extend(["--duration", "0.3", "--out"].map(String::from));
        a.push(out.display().to_string());
        a
    };
    // The progress lines come at every tenth of the 1800 runs; signal at the first.
    let (status, seen, kept) = pvfc_tests::sigint_at_line(
        env!("CARGO_BIN_EXE_pvfc"),
        &args("300", &out),
        "pvfc: paper-simulation: sweep: 10% (",
        Duration::from_secs(300),
    );
    assert_eq!(status.code(), Some(130), "{seen:?}");
    let last = seen.last().cloned().unwrap_or_default();
    assert_eq!(
        last,
        format!(
            "pvfc: interrupted by SIGINT: kept the {kept} finished samples of 300 in {}",
            out.display()
        )
    );
    // A tenth of the runs is 30 samples' worth, most of it from the first samples.
    assert!((1..300).contains(&kept), "{kept}");
    let mut files = folder(&out);
    let json: serde_json::Value = serde_json::from_slice(&files["sweep.json"]).unwrap();
    assert_eq!(json["interrupted"], true);
    assert_eq!(json["samples"], kept);
    assert_eq!(json["samples_requested"], 300);
    let timing: serde_json::Value = serde_json::from_slice(&files["timing.json"]).unwrap();
    assert_eq!(timing["samples"], kept);
    // The same files as `--samples K`, markers, timing and command line aside.
    let again = dir.join("again");
    let o = pvfc(
        &args(&kept.to_string(), &again)
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let mut expected = folder(&again);
    for f in [&mut files, &mut expected] {
        f.remove("timing.json").unwrap();
        f.remove("provenance.json").unwrap();
    }
    let files = without_markers(&files, kept, 300);
    assert_eq!(
        files.keys().collect::<Vec<_>>(),
        expected.keys().collect::<Vec<_>>()
    );
    for (name, bytes) in &expected {
        assert!(
            bytes == &files[name],
            "{name} differs from --samples {kept}"
        );
    }
    let mut beside: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    beside.sort();
    assert_eq!(beside, ["again", "out"], "nothing left beside the folders");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `sweep.json` and `sweep.md` of an interrupted sweep with their markers taken out: what a
/// sweep of the kept samples writes. Fails if a marker is missing.
fn without_markers(
    files: &BTreeMap<String, Vec<u8>>,
    kept: usize,
    requested: usize,
) -> BTreeMap<String, Vec<u8>> {
    let mut files = files.clone();
    let json = String::from_utf8(files["sweep.json"].clone()).unwrap();
    let marked = format!("  \"samples_requested\": {requested},\n  \"interrupted\": true,\n");
    assert!(json.contains(&marked), "no markers in\n{json}");
    let plain = format!("  \"samples_requested\": {kept},\n  \"interrupted\": false,\n");
    files.insert(
        "sweep.json".into(),
        json.replace(&marked, &plain).into_bytes(),
    );
    let md = String::from_utf8(files["sweep.md"].clone()).unwrap();
    let first = md.lines().next().unwrap_or_default().to_string();
    assert!(
        first.starts_with(&format!(
            "interrupted: {kept} of {requested} samples finished;"
        )),
        "{first}"
    );
    let rest = md.strip_prefix(&format!("{first}\n\n")).unwrap();
    files.insert("sweep.md".into(), rest.as_bytes().to_vec());
    files
}

#[test]
fn a_stopped_sweep_keeps_the_samples_whose_runs_all_finished() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let sc = noisy_scenario(0.05);
    let schemes = sweep::schemes(sc.sweep.as_ref().unwrap()).len();
    assert_eq!(schemes, 6);
    // Stop once two samples and half of the third have finished: on one thread the runs go
    // in order, so samples 0 and 1 are kept and the third's finished runs are not.
    let runs = AtomicUsize::new(0);
    let limit = 2 * schemes + schemes / 2;
    let stop = || runs.load(Ordering::Relaxed) >= limit;
    let done = || {
        runs.fetch_add(1, Ordering::Relaxed);
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let kept = pool
        .install(|| sweep::sweep_until_stopped(&sc, 9, 8, &stop, &done))
        .unwrap();
    assert!(kept.interrupted());
    assert_eq!(kept.samples_requested, 8);
    assert_eq!(kept.draws.samples.len(), 2);
    assert_eq!(kept.records.len(), 2);
    // The same sweep as one of two samples, markers aside.
    let two = in_pool(1, &sc, 9, 2).unwrap();
    assert!(!two.interrupted());
    assert_eq!(two.draws, kept.draws);
    let files = without_markers(&as_map(sweep_files(&kept)), 2, 8);
    let expected = as_map(sweep_files(&two));
    assert_eq!(
        files.keys().collect::<Vec<_>>(),
        expected.keys().collect::<Vec<_>>()
    );
    for (name, bytes) in &expected {
        assert!(
            bytes == &files[name],
            "{name} differs from the two-sample sweep's"
        );
    }
    // The all-or-nothing entry point refuses the partial sweep.
    runs.store(0, Ordering::Relaxed);
    let all = pool.install(|| sweep::sweep(&sc, 9, 8, &stop, &done));
    assert_eq!(all.unwrap_err(), SweepError::Interrupted);
    // A stop before any sample finished keeps nothing.
    let none = pool.install(|| sweep::sweep_until_stopped(&sc, 9, 8, &|| true, &|| {}));
    assert_eq!(none.unwrap_err(), SweepError::Interrupted);
}

/// Column `name` of the CSV row of `sample` and `scheme` in `sweep.csv`.
fn csv_cell(csv: &str, sample: usize, scheme: &str, name: &str) -> String {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == name).unwrap();
    let row = lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .find(|r| r[0] == sample.to_string() && r[2] == scheme)
        .unwrap_or_else(|| panic!("no row {sample} {scheme}"));
    row[col].to_string()
}

/// The paper's simulation with every optional draw switched on (estimate errors, target
/// geometry, pixel noise), as a file.
fn noisy_file(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(path("paper-simulation.toml")).unwrap();
    let body = text
        .replace("noise_std = 0.0 ", "noise_std = 0.5 ")
        .replace(
            "# [sweep.g_ee] omitted: an exact initial estimate, as in [initial]\n# [sweep.points] omitted: the points of [camera]\n",
            "[sweep.g_ee]\nposition_radius = 0.02\nrotation_radius = 0.05\n\n[sweep.points]\nxy = 0.01\nz = 0.02\n",
        );
    assert!(body.contains("[sweep.g_ee]") && body.contains("noise_std = 0.5"));
    let f = dir.join("noisy.toml");
    std::fs::write(&f, body).unwrap();
    f
}

#[test]
fn an_exported_sample_reruns_its_row_of_the_sweep() {
    let dir = scratch("sample");
    let file = noisy_file(&dir);
    let file = file.to_str().unwrap();
    let sweep_out = dir.join("sweep");
    let o = pvfc(&[
        "sweep",
        file,
        "--samples",
        "3",
        "--seed",
        "21",
        "--duration",
        "0.1",
        "--out",
        sweep_out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(sweep_out.join("sweep.csv")).unwrap();
    let export = dir.join("sample");
    let o = pvfc(&[
        "sweep",
        file,
        "--seed",
        "21",
        "--sample",
        "2",
        "--duration",
        "0.1",
        "--out",
        export.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    let mut names: Vec<String> = folder(&export).into_keys().collect();
    names.sort();
    assert_eq!(
        names,
        [
            "provenance.json",
            "sample-2-constant-passivity.toml",
            "sample-2-constant-rhc.toml",
            "sample-2-hybrid-passivity.toml",
            "sample-2-hybrid-rhc.toml",
            "sample-2-image-passivity.toml",
            "sample-2-image-rhc.toml",
            "scenarios/noisy.toml",
        ]
    );
    assert!(stdout.contains("sample-2-image-rhc.toml"), "{stdout}");
    for (scheme, name) in [
        ("image/rhc", "sample-2-image-rhc.toml"),
        ("constant/passivity", "sample-2-constant-passivity.toml"),
    ] {
        let exported = export.join(name);
        let text = std::fs::read_to_string(&exported).unwrap();
        // The [sweep] table stays, for simulate's verdict by the same tolerances.
        assert!(
            text.contains("[sweep]") && !text.contains("[reproduce]"),
            "{text}"
        );
        // What was drawn is in the file as sweep.csv has it, bit for bit.
        let sc = Scenario::load(&exported, &Overrides::default()).unwrap();
        let cell = |n: &str| csv_cell(&csv, 2, scheme, n);
        assert_eq!(sc.sensor.seed.to_string(), cell("noise_seed"));
        assert_eq!(sc.sensor.noise_std, 0.5);
        for (k, c) in ["p0_x", "p0_y", "p0_z"].iter().enumerate() {
            assert_eq!(sc.g_co0.p[k], cell(c).parse::<f64>().unwrap(), "{c}");
        }
        let summary_of = |o: &Output| -> serde_json::Value {
            assert!(o.status.success(), "{}", stderr(o));
            serde_json::from_slice(&o.stdout).unwrap()
        };
        let run = dir.join(format!("run-{}", name.trim_end_matches(".toml")));
        let s = summary_of(&pvfc(&[
            "simulate",
            exported.to_str().unwrap(),
            "--json",
            "--out",
            run.to_str().unwrap(),
        ]));
        // The estimate's rotation is read back from a rotation vector (about 1e-15): the
        // figures agree far closer than another sample's (which differ at 1e-2).
        let close = |sample: usize| {
            [
                "final_position_error",
                "final_rotation_error_deg",
                "max_abs_eta",
                "cost_planned",
                "cost_final",
            ]
            .iter()
            .all(|k| {
                let row: f64 = csv_cell(&csv, sample, scheme, k).parse().unwrap();
                let ran = s[*k].as_f64().unwrap();
                (row - ran).abs() <= 1e-9 * row.abs().max(1e-12)
            })
        };
        assert!(close(2), "{scheme}: {s} against sample 2 of\n{csv}");
        assert!(
            !close(1) && !close(0),
            "{scheme}: the samples do not differ"
        );
        assert_eq!(
            s["planner_status"].as_str().unwrap(),
            csv_cell(&csv, 2, scheme, "planner_status")
        );
        assert_eq!(csv_cell(&csv, 2, scheme, "outcome"), "not_converged");
        assert_eq!(
            s["outcome"], "not_converged",
            "{scheme}: simulate's verdict"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A sample file of a file whose description has the longest length accepted still reads
/// back: its description (the sample's words, then the file's) is shortened to fit.
#[test]
fn a_sample_of_the_longest_name_and_description_reads_back() {
    let dir = scratch("sample-description");
    let text = std::fs::read_to_string(path("paper-simulation.toml")).unwrap();
    let line = |key: &str| {
        text.lines()
            .find(|l| l.starts_with(&format!("{key} = ")))
            .unwrap()
    };
    let file = dir.join("long.toml");
    // 200 bytes, the most a name may have, and 1000 of description.
    let name = format!("n{}", "é".repeat(99) + "x");
    assert_eq!(name.len(), 200);
    let edited = text
        .replacen(
            line("description"),
            &format!("description = \"{}\"", "é".repeat(500)),
            1,
        )
        .replacen(line("name"), &format!("name = \"{name}\""), 1);
    std::fs::write(&file, edited).unwrap();
    let export = dir.join("sample");
    let o = pvfc(&[
        "sweep",
        file.to_str().unwrap(),
        "--seed",
        "1",
        "--sample",
        "0",
        "--out",
        export.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let sc = Scenario::load(
        &export.join("sample-0-image-rhc.toml"),
        &Overrides::default(),
    )
    .unwrap();
    assert!(
        sc.description
            .starts_with(&format!("sample 0 of the sweep of `{name}`")),
        "{}",
        sc.description
    );
    assert!(sc.description.ends_with("éé..."), "{}", sc.description);
    assert!(sc.description.len() <= 1000);
    // The name is shortened at a character to leave room for what marks the sample.
    assert!(sc.name.ends_with("éé-sample-0-image-rhc"), "{}", sc.name);
    assert!(
        sc.name.starts_with("né") && sc.name.len() <= 200,
        "{}",
        sc.name
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_sample_is_one_line_naming_the_option() {
    let dir = scratch("bad-sample");
    let out = dir.join("out");
    let out = out.to_str().unwrap();
    let sim = path("paper-simulation.toml").display().to_string();
    let one_line_2 = |args: &[&str], needles: &[&str]| {
        let o = pvfc(args);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        let e = stderr(&o);
        assert_eq!(e.lines().count(), 1, "{e}");
        for n in needles {
            assert!(e.contains(n), "{n} not in {e}");
        }
    };
    one_line_2(
        &[
            "sweep", &sim, "--seed", "1", "--sample", "1000000", "--out", out,
        ],
        &["--sample 1000000: must be a sample index, a whole number from 0 to 999999"],
    );
    one_line_2(
        &[
            "sweep",
            &sim,
            "--seed",
            "1",
            "--sample",
            "1",
            "--samples",
            "2",
            "--out",
            out,
        ],
        &["--sample", "cannot be used with", "--samples"],
    );
    one_line_2(
        &["sweep", &sim, "--seed", "1", "--out", out],
        &["--samples", "--sample"],
    );
    // Ranges that never give a valid start.
    let text = std::fs::read_to_string(path("paper-simulation.toml")).unwrap();
    let body = text
        .replace(
            "position_min = [-0.25, -0.35, -1.35]",
            "position_min = [2.0, -0.35, -1.35]",
        )
        .replace(
            "position_max = [0.25, 0.35, -1.35]",
            "position_max = [3.0, 0.35, -1.35]",
        );
    assert_ne!(body, text);
    let f = dir.join("far.toml");
    std::fs::write(&f, body).unwrap();
    one_line_2(
        &[
            "sweep",
            f.to_str().unwrap(),
            "--seed",
            "1",
            "--sample",
            "7",
            "--out",
            out,
        ],
        &[
            "--sample 7: no valid draw in 1000",
            "outside the field of view: 1000",
            "far.toml",
        ],
    );
    assert!(!Path::new(out).exists(), "nothing written on an error");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Without `[sweep.g_ee]` the estimate is exact and every drawn value is written as drawn:
/// the rerun's figures are those of the row bit for bit.
#[test]
fn an_exported_sample_with_an_exact_estimate_reruns_its_row_bit_for_bit() {
    let dir = scratch("sample-exact");
    // Rotations about every axis, so that a rotation vector written other than as drawn
    // (log of the matrix) would show.
    let text = std::fs::read_to_string(path("paper-simulation.toml")).unwrap();
    let body = text.replace(
        "rotation_radius = [0.0, 0.0, 1.5707963267948966]",
        "rotation_radius = [0.2, 0.2, 1.5707963267948966]",
    );
    assert_ne!(body, text);
    let file = dir.join("tilted.toml");
    std::fs::write(&file, body).unwrap();
    let base = Scenario::load(&file, &Overrides::default()).unwrap();
    let file = file.display().to_string();
    let run = |args: &[&str]| {
        let o = pvfc(args);
        assert!(o.status.success(), "{}", stderr(&o));
        o
    };
    let sw = dir.join("sweep");
    let ex = dir.join("sample");
    let common = ["--seed", "8", "--duration", "0.1", "--out"];
    run(&[
        &["sweep", &file, "--samples", "2"][..],
        &common,
        &[sw.to_str().unwrap()],
    ]
    .concat());
    run(&[
        &["sweep", &file, "--sample", "1"][..],
        &common,
        &[ex.to_str().unwrap()],
    ]
    .concat());
    let csv = std::fs::read_to_string(sw.join("sweep.csv")).unwrap();
    let exported = ex.join("sample-1-hybrid-rhc.toml");
    let out = dir.join("run");
    let o = run(&[
        "simulate",
        exported.to_str().unwrap(),
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    // The file gives the drawn poses bit for bit.
    let drawn = sweep::draw_sample(&base, 8, 1).unwrap();
    let read = Scenario::load(&exported, &Overrides::default()).unwrap();
    assert_eq!(read.g_co0, drawn.g_co0);
    let text = std::fs::read_to_string(&exported).unwrap();
    let written = pvfc_sim::scenario::parse_file(&text, "f", &Overrides::default()).unwrap();
    assert_eq!(
        written.initial.g_co, drawn.g_co0_spec,
        "the rotation vector as drawn"
    );
    assert_eq!(read.g_bar0, drawn.g_bar0);
    assert_ne!(drawn.g_co0.r[(0, 2)], 0.0, "a tilted start");
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in [
        "final_position_error",
        "final_rotation_error_deg",
        "max_abs_eta",
        "seconds_outside_fov",
        "cost_planned",
        "cost_final",
        "max_residual",
    ] {
        let row: f64 = csv_cell(&csv, 1, "hybrid/rhc", k).parse().unwrap();
        assert_eq!(row, s[k].as_f64().unwrap(), "{k}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The writer of the exported files: every shipped scenario reads back as the same values,
/// a seed beyond `i64` included.
#[test]
fn scenario_files_read_back_as_written() {
    use pvfc_sim::scenario::{parse_file, to_toml};
    let mut n = 0;
    for entry in std::fs::read_dir(path("")).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let text = std::fs::read_to_string(&p).unwrap();
        let mut file = parse_file(&text, "a.toml", &Overrides::default()).unwrap();
        file.sensor.seed = u64::MAX - 1;
        let written = to_toml(&file).unwrap();
        let back = parse_file(&written, "b.toml", &Overrides::default()).unwrap();
        assert_eq!(
            serde_json::to_value(&file).unwrap(),
            serde_json::to_value(&back).unwrap(),
            "{}",
            p.display()
        );
        assert!(Scenario::from_toml(&written, "b.toml", &Overrides::default()).is_ok());
        n += 1;
    }
    assert!(n >= 4, "{n} scenarios");
}

/// Every count of one that a sweep prints or writes, in words: `1 sample`, not `1 samples`.
/// A sweep of one sample of one scheme (the constant target under the passivity law) on one
/// thread, and the export of one sample.
#[test]
fn counts_of_one_are_singular_in_what_a_sweep_prints_and_writes() {
    let dir = scratch("singular");
    let text = std::fs::read_to_string(path("paper-simulation.toml")).unwrap();
    let one_scheme = text
        .replacen(
            "references = [\"constant\", \"image\", \"hybrid\"]",
            "references = [\"constant\"]",
            1,
        )
        .replacen(
            "laws = [\"passivity\", \"rhc\"]",
            "laws = [\"passivity\"]",
            1,
        );
    assert_ne!(one_scheme, text);
    let file = dir.join("one.toml");
    std::fs::write(&file, one_scheme).unwrap();
    let f = file.to_str().unwrap();
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let common = ["--seed", "1", "--duration", "0.004", "--out", o];
    let mut args = vec!["sweep", f, "--samples", "1", "--threads", "1"];
    args.extend(common);
    let run = pvfc(&args);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let stdout = String::from_utf8_lossy(&run.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&run.stderr).into_owned();
    assert!(stdout.contains("pvfc: 1 sample (1 run) in "), "{stdout}");
    assert!(stdout.contains(" s on 1 thread: "), "{stdout}");
    assert!(stderr.contains("(1/1 run)"), "{stderr}");
    let md = std::fs::read_to_string(out.join("sweep.md")).unwrap();
    assert!(
        md.contains("Sweep of `paper-simulation`: 1 sample, seed 1, 0.004 s per run; 0 draws"),
        "{md}"
    );
    let svg = std::fs::read_to_string(out.join("success_rate.svg")).unwrap();
    assert!(svg.contains("1 sample, seed 1"), "success_rate.svg");
    assert!(
        svg.contains("of 1 run succeed") && svg.contains("0 leave the FOV"),
        "success_rate.svg"
    );
    let mut args = vec!["sweep", f, "--sample", "0"];
    args.extend(common);
    let export = pvfc(&args);
    assert!(
        export.status.success(),
        "{}",
        String::from_utf8_lossy(&export.stderr)
    );
    let exported = String::from_utf8_lossy(&export.stdout).into_owned();
    assert!(
        exported.contains(": 1 scenario file (1 scheme); wrote "),
        "{exported}"
    );
    // Nowhere a plural after a count of one.
    let plural = [
        "samples", "runs", "schemes", "threads", "files", "draws", "periods",
    ];
    for text in [&stdout, &stderr, &md, &svg, &exported] {
        for word in plural {
            assert!(!text.contains(&format!(" 1 {word}")), "1 {word} in {text}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
