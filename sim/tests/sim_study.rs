//! `pvfc study` end to end: a grid's rows in the documented order with the numbers of
//! `pvfc simulate` run on the same values (the independent check), the depth weight of the
//! `visual_servo_depth` model lowering the final error, hostile `--set` arguments refused on
//! one line with nothing written, the same bytes for one and two worker threads, and the
//! finished points kept on SIGINT.

use std::path::{Path, PathBuf};
use std::process::Output;

use pvfc_tests::{scenario_file as scenario, stderr_text as stderr};

fn pvfc(args: &[&str]) -> Output {
    pvfc_tests::run(env!("CARGO_BIN_EXE_pvfc"), args)
}

fn scratch(test: &str) -> PathBuf {
    pvfc_tests::scratch("study", test)
}

/// The cells of one CSV line: a quoted cell may hold commas, `""` is a quote in it.
fn cells(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut quoted) = (Vec::new(), String::new(), false);
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// `study.csv` as its header and rows of cells.
fn read_csv(out: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(out.join("study.csv")).unwrap();
    let mut lines = text.lines().map(cells);
    let header = lines.next().expect("a header");
    (header, lines.collect())
}

/// The cell of column `name` in `row`.
fn cell<'a>(header: &[String], row: &'a [String], name: &str) -> &'a str {
    let i = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"));
    &row[i]
}

fn number(header: &[String], row: &[String], name: &str) -> f64 {
    cell(header, row, name)
        .parse()
        .unwrap_or_else(|_| panic!("{name}: not a number"))
}

const DURATION: &str = "0.06";

/// `pvfc study` of the paper's simulation: `--set S` for each of `sets`, then `options`,
/// then `--out out`.
fn study_args(sets: &[&str], options: &[&str], out: &Path) -> Vec<String> {
    let mut args = vec!["study".to_string(), scenario("paper-simulation.toml")];
    for s in sets {
        args.extend(["--set".to_string(), s.to_string()]);
    }
    args.extend(options.iter().map(|o| o.to_string()));
    args.extend(["--out".to_string(), out.display().to_string()]);
    args
}

fn study(sets: &[&str], options: &[&str], out: &Path) -> Output {
    let args = study_args(sets, options, out);
    pvfc(&args.iter().map(String::as_str).collect::<Vec<_>>())
}

#[test]
fn a_grid_has_the_numbers_of_simulate_for_each_point() {
    let dir = scratch("grid");
    let out = dir.join("out");
    let file = scenario("paper-simulation.toml");
    let o = study(
        &["rhc.horizon=0.04,0.4", "controller.planner=true,false"],
        &["--duration", DURATION],
        &out,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (header, rows) = read_csv(&out);
    assert_eq!(
        header[..3],
        ["rhc.horizon", "controller.planner", "outcome"]
    );
    // The first --set varies slowest.
    let keys: Vec<(&str, &str)> = rows.iter().map(|r| (&*r[0], &*r[1])).collect();
    assert_eq!(
        keys,
        [
            ("0.04", "true"),
            ("0.04", "false"),
            ("0.4", "true"),
            ("0.4", "false")
        ]
    );
    for row in &rows {
        let planner = if row[1] == "true" { "on" } else { "off" };
        let sim = pvfc(&[
            "simulate",
            &file,
            "--horizon",
            &row[0],
            "--planner",
            planner,
            "--duration",
            DURATION,
            "--json",
            "--out",
            dir.join("simulate").to_str().unwrap(),
        ]);
        assert!(sim.status.success(), "{}", stderr(&sim));
        let s: serde_json::Value = serde_json::from_slice(&sim.stdout).unwrap();
        for key in [
            "final_position_error",
            "final_rotation_error_deg",
            "cost_planned",
            "cost_final",
            "max_abs_eta",
            "seconds_outside_fov",
            "max_residual",
        ] {
            assert_eq!(
                number(&header, row, key),
                s[key].as_f64().unwrap(),
                "{key} at {row:?}"
            );
        }
        assert_eq!(
            cell(&header, row, "outcome"),
            s["outcome"].as_str().unwrap()
        );
        assert_eq!(cell(&header, row, "failure"), "");
    }
    let md = std::fs::read_to_string(out.join("study.md")).unwrap();
    assert!(md.contains("2 keys varied"), "{md}");
    assert!(md.contains("4 points"), "{md}");
    assert!(out.join("provenance.json").is_file());
    assert!(out.join("scenarios/paper-simulation.toml").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_depth_weight_lowers_the_final_error_of_a_deeper_start() {
    let dir = scratch("depth");
    let out = dir.join("out");
    // The paper's start 25 cm deeper along the optical axis, the constant target: the
    // control error is then mostly depth, which q_dz weighs on its own.
    let o = study(
        &[
            "controller.model=visual_servo_depth",
            "controller.planner=false",
            "initial.g_co.p=[0.2, 0.2, -1.6]",
            "initial.g_bar.p=[0.2, 0.2, -1.6]",
            "weights.q_dz=0,1000",
        ],
        &["--duration", "0.3"],
        &out,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (header, rows) = read_csv(&out);
    assert_eq!(rows.len(), 2);
    let error = |i: usize| number(&header, &rows[i], "final_position_error");
    assert_eq!(cell(&header, &rows[0], "weights.q_dz"), "0");
    assert_eq!(cell(&header, &rows[1], "weights.q_dz"), "1000");
    assert!(
        error(1) < 0.9 * error(0),
        "final position error {} m with q_dz = 1000, {} m with q_dz = 0",
        error(1),
        error(0)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A noise seed above 2^63 - 1, which a TOML value cannot hold (half of the files `pvfc
/// sweep --sample` writes have one), is studied with its noise: each point's numbers are
/// those of `pvfc simulate` on the same file, and another seed gives other numbers.
#[test]
fn a_seed_beyond_a_toml_integer_is_studied_with_its_noise() {
    let dir = scratch("bigseed");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(scenario("paper-experiment.toml")).unwrap();
    assert!(
        text.contains("\nseed = 2013 "),
        "the experiment's seed line moved"
    );
    let file = |seed: &str| {
        let path = dir.join(format!("seed-{seed}.toml"));
        std::fs::write(
            &path,
            text.replace("\nseed = 2013 ", &format!("\nseed = {seed} ")),
        )
        .unwrap();
        path.display().to_string()
    };
    let final_error = |path: &str| {
        let out = dir.join("out");
        let o = pvfc(&[
            "study",
            path,
            "--set",
            "rhc.horizon=0.04,0.1",
            "--duration",
            "0.2",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let (header, rows) = read_csv(&out);
        let simulated: Vec<f64> = rows
            .iter()
            .map(|row| {
                let sim = pvfc(&[
                    "simulate",
                    path,
                    "--horizon",
                    &row[0],
                    "--duration",
                    "0.2",
                    "--json",
                    "--out",
                    dir.join("simulate").to_str().unwrap(),
                ]);
                assert!(sim.status.success(), "{}", stderr(&sim));
                let s: serde_json::Value = serde_json::from_slice(&sim.stdout).unwrap();
                s["final_position_error"].as_f64().unwrap()
            })
            .collect();
        let studied: Vec<f64> = rows
            .iter()
            .map(|r| number(&header, r, "final_position_error"))
            .collect();
        assert_eq!(studied, simulated, "{path}");
        studied
    };
    let big = final_error(&file("18446744073709551615"));
    let other = final_error(&file("7"));
    assert!(big != other, "the seed changed nothing: {big:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn hostile_settings_are_one_line_errors_and_write_nothing() {
    let dir = scratch("hostile");
    let out = dir.join("out");
    // Each: the --set arguments, then what the one error line must name (key, value,
    // reason).
    let cases: [(&[&str], &[&str]); 8] = [
        (&["rhc.foo=1"], &["rhc.foo=1", "rhc.foo", "unknown field"]),
        (
            &["weights.q_zz=1"],
            &["weights.q_zz=1", "unknown field", "visual_servo"],
        ),
        (&["rhc.n=2.5"], &["rhc.n", "2.5", "must be a whole number"]),
        (&["weights.rho=-1"], &["weights.rho", "-1", "must be"]),
        (&["rhc.n="], &["rhc.n", "no values"]),
        (&["rhc.n=10", "rhc.n=20"], &["rhc.n=20", "given twice"]),
        (&["rhc.n"], &["rhc.n", "no `=`"]),
        (&["weights.rho=1\n2"], &["weights.rho", "1 2", "one line"]),
    ];
    for (sets, words) in cases {
        let o = study(sets, &["--duration", DURATION], &out);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{sets:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{sets:?}: {err}");
        assert!(err.starts_with("pvfc: error: "), "{sets:?}: {err}");
        for w in words {
            assert!(err.contains(w), "{sets:?}: `{w}` not in {err}");
        }
        assert!(!out.exists(), "{sets:?} wrote {}", out.display());
    }
    // A bad value anywhere in the grid runs nothing, the first points included.
    let o = study(&["rhc.kmax=5,10,0"], &["--duration", DURATION], &out);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("rhc.kmax = 0"), "{}", stderr(&o));
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A key of thousands of names (`a.a.a...`, or as many indices) is refused on one line:
/// the edit created a table per name, and writing, reading and freeing that document
/// recursed once per level, so 5000 names overflowed the stack and aborted the program
/// (SIGABRT, no message).
#[test]
fn a_key_of_thousands_of_names_is_refused_not_a_stack_overflow() {
    let dir = scratch("deep-key");
    let out = dir.join("out");
    let names = vec!["a"; 20_000].join(".");
    let indices = format!("camera.points{}", "[0]".repeat(20_000));
    for key in [
        names,
        format!("weights.{}", vec!["q"; 20_000].join(".")),
        indices,
    ] {
        let o = study(&[&format!("{key}=1")], &["--duration", DURATION], &out);
        let err = stderr(&o);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{}",
            pvfc_sim::text::snippet(&err)
        );
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.starts_with("pvfc: error: --set "), "{err}");
        assert!(
            err.contains("names and indices; a scenario key has at most 32"),
            "{err}"
        );
        assert!(!out.exists());
    }
    // The schema's deepest keys still read.
    let o = study(&["initial.g_co.p[2]=-1.35"], &["--duration", "0.004"], &out);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

/// An array index may be written with leading zeros (`p[02]` is `p[2]`): it names the
/// same element, so two spellings of one key are one key given twice (else the later list
/// silently replaced the earlier one, whose column then showed values that never ran), and
/// the key's figure is named by the short spelling (300 zeros made a name too long to
/// write, after every run).
#[test]
fn an_index_with_leading_zeros_is_the_same_key() {
    let dir = scratch("zeros");
    let out = dir.join("out");
    let o = study(
        &["initial.g_co.p[2]=-1.35,-1.3", "initial.g_co.p[02]=-1.4"],
        &["--duration", DURATION],
        &out,
    );
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("given twice"), "{err}");
    assert!(err.contains("initial.g_co.p[2]=-1.35,-1.3"), "{err}");
    assert!(!out.exists());
    let zeros = format!("initial.g_co.p[{}2]=-1.35,-1.3", "0".repeat(300));
    let o = study(&[&zeros], &["--duration", "0.004"], &out);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("final_error_initial.g_co.p_2_.svg").is_file());
    let (header, _) = read_csv(&out);
    assert_eq!(header[0], "initial.g_co.p[2]");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn one_and_two_threads_give_the_same_bytes() {
    let dir = scratch("threads");
    let run = |threads: &str| {
        let out = dir.join(format!("out{threads}"));
        let o = study(
            &["rhc.n=5,10", "controller.law=passivity,rhc"],
            &["--duration", DURATION, "--threads", threads],
            &out,
        );
        assert!(o.status.success(), "{}", stderr(&o));
        let read = |name: &str| std::fs::read(out.join(name)).unwrap();
        // A figure for the numeric key only, none for the law's words.
        assert!(!out.join("final_error_controller.law.svg").exists());
        (
            read("study.csv"),
            read("study.md"),
            read("final_error_rhc.n.svg"),
        )
    };
    let one = run("1");
    let two = run("2");
    assert_eq!(String::from_utf8_lossy(&one.0).lines().count(), 5);
    // The other key's points are told apart: a line and a legend entry per law.
    let figure = String::from_utf8_lossy(&one.2);
    for law in ["controller.law = passivity", "controller.law = rhc"] {
        assert!(figure.contains(law), "`{law}` not in the figure's legend");
    }
    assert!(one.0 == two.0, "study.csv differs between 1 and 2 threads");
    assert!(one.1 == two.1, "study.md differs between 1 and 2 threads");
    assert!(one.2 == two.2, "the figure differs between 1 and 2 threads");
    let _ = std::fs::remove_dir_all(&dir);
}

/// SIGINT once a tenth of the points ran: exit 130, and the folder holds the points that
/// finished, in grid order, each row the same as a study of that point alone, `study.md`
/// saying how many of the grid's points it lists.
#[test]
fn sigint_keeps_the_finished_points() {
    let dir = scratch("sigint");
    let out = dir.join("out");
    let seeds: Vec<String> = (0..400).map(|i| i.to_string()).collect();
    let grid = format!("sensor.seed={}", seeds.join(","));
    let (status, seen, kept) = pvfc_tests::sigint_at_line(
        env!("CARGO_BIN_EXE_pvfc"),
        &study_args(&[&grid], &["--duration", "0.3", "--threads", "1"], &out),
        "pvfc: paper-simulation: study: 10% (",
        std::time::Duration::from_secs(300),
    );
    assert_eq!(status.code(), Some(130), "{seen:?}");
    let last = seen.last().cloned().unwrap_or_default();
    assert!((40..400).contains(&kept), "{kept}");
    assert_eq!(
        last,
        format!(
            "pvfc: interrupted by SIGINT: kept the {kept} finished points of 400 in {}",
            out.display()
        )
    );
    let md = std::fs::read_to_string(out.join("study.md")).unwrap();
    assert!(
        md.starts_with(&format!(
            "interrupted: {kept} of 400 points finished; the others are not listed\n"
        )),
        "{md}"
    );
    let (header, rows) = read_csv(&out);
    assert_eq!(rows.len(), kept);
    let listed: Vec<u64> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
    assert!(listed.windows(2).all(|w| w[0] < w[1]), "{listed:?}");
    // A kept row is the point's run, whatever else was stopped.
    let alone = dir.join("alone");
    let one = format!("sensor.seed={}", listed[0]);
    let o = study(&[&one], &["--duration", "0.3"], &alone);
    assert!(o.status.success(), "{}", stderr(&o));
    let (header_alone, rows_alone) = read_csv(&alone);
    assert_eq!(header_alone, header);
    assert_eq!(rows_alone[0], rows[0]);
    let _ = std::fs::remove_dir_all(&dir);
}
