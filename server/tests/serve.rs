//! The loop over the socket is the in-process loop: the paper's closed loop, a robot that
//! executes less than it is told and loses frames, a tour of goals, one loop per client;
//! and the program's life (its first line, `--once`, SIGINT and SIGTERM, bad arguments).

mod common;

use std::time::Duration;

use common::*;
use pvfc::camera::Features;
use pvfc::controller::ControlLaw;
use pvfc::nalgebra::Vector3;
use pvfc::se3::{self, Pose, PoseDistance, Twist};
use pvfc_server::{Info, Limits, PROTOCOL_VERSION};
use pvfc_sim::{Overrides, Scenario};

/// The paper's 750 periods over the socket: every velocity, input, reference and report is
/// the in-process loop's to the bit, and the camera reaches the goal.
#[test]
fn the_papers_closed_loop_over_the_socket_is_the_in_process_loop_to_the_bit() {
    let sc = paper();
    let mut lp = twin(&sc);
    let server = Serve::paper(&[]);
    let mut client = server.connect();
    let dt = sc.dt;
    let mut g_co = sc.g_co0;
    assert_eq!(sc.steps(), 750);
    for k in 0..sc.steps() {
        let t = k as f64 * dt;
        let features = sc.camera.project(&g_co);
        let ok = client.ok(&period("step", t, &features));
        let out = lp.step(t, &features).expect("the in-process period");
        let v_wc = numbers(&ok["v_wc"]);
        assert_eq!(bits(&v_wc), bits(out.v_wc.as_slice()), "v_wc at period {k}");
        assert_eq!(bits(&numbers(&ok["u"])), bits(out.u.as_slice()), "u at {k}");
        assert_eq!(bits(&numbers(&ok["v_cd"])), bits(out.v_cd.as_slice()));
        assert_eq!(bits(&numbers(&ok["f_bar"])), bits(&out.f_bar));
        assert_eq!(pose_of(&ok["g_cd"]), out.g_cd, "g_cd at {k}");
        let plan = out.planner.expect("the paper's scenario plans");
        assert_eq!(ok["planner"]["phi"].as_f64(), Some(plan.phi));
        assert_eq!(
            ok["planner"]["min_fov_margin"].as_f64(),
            Some(plan.min_fov_margin)
        );
        assert_eq!(ok["planner"]["fov_margin"].as_f64(), Some(plan.fov_margin));
        assert_eq!(ok["planner"]["time"].as_f64(), Some(plan.time));
        let status = lp.law().solver_status().expect("the receding-horizon law");
        assert_eq!(ok["solver"]["optimality"].as_f64(), Some(status.optimality));
        g_co = se3::exp(&(-out.v_wc * dt)).compose(&g_co);
        assert!(
            sc.camera.in_fov(&sc.camera.project(&g_co)),
            "a feature left the view"
        );
    }
    let e = sc.g_cd_f.inverse_compose(&g_co);
    assert!(e.p.norm() < 1e-3, "{} m from the goal", e.p.norm());
    assert!(
        e.rotation_angle() < 0.1f64.to_radians(),
        "{} rad",
        e.rotation_angle()
    );
    // The estimate the server ends with is the in-process loop's.
    assert_eq!(
        pose_of(&client.ok(r#"{"estimate": null}"#)),
        *lp.observer().estimate()
    );
}

/// `command` and `commit` with what a slow robot executed (90 % of the command), and a lost
/// frame every 50 periods (`skip` with the velocity held): the same loop as in-process.
#[test]
fn command_commit_and_skip_are_the_in_process_calls() {
    let sc = paper();
    let mut lp = twin(&sc);
    let server = Serve::paper(&[]);
    let mut client = server.connect();
    let dt = sc.dt;
    let mut g_co = sc.g_co0;
    let mut held = Twist::zeros();
    let mut skipped = 0;
    for k in 0..sc.steps() {
        let t = k as f64 * dt;
        if k % 50 == 49 {
            assert_eq!(client.ok(&velocity("skip", &held)), serde_json::Value::Null);
            lp.skip(&held).unwrap();
            skipped += 1;
        } else {
            let features = sc.camera.project(&g_co);
            let ok = client.ok(&period("command", t, &features));
            let out = lp.command(t, &features).unwrap();
            assert_eq!(
                bits(&numbers(&ok["v_wc"])),
                bits(out.v_wc.as_slice()),
                "{k}"
            );
            held = out.v_wc * 0.9;
            assert_eq!(
                client.ok(&velocity("commit", &held)),
                serde_json::Value::Null
            );
            lp.commit(&held).unwrap();
        }
        g_co = se3::exp(&(-held * dt)).compose(&g_co);
        // Both observers moved alike.
        if k % 25 == 0 {
            let estimate = pose_of(&client.ok(r#"{"estimate": null}"#));
            assert_eq!(estimate, *lp.observer().estimate(), "estimate at {k}");
        }
    }
    assert_eq!(skipped, 15);
    let e = sc.g_cd_f.inverse_compose(&g_co);
    assert!(e.p.norm() < 0.01, "{} m from the goal", e.p.norm());
}

/// A tour of two goals that moves on when `goal_distance` is within 1 mm and 0.1 degree:
/// every distance is the in-process loop's, the goal moves at the same period (given as a
/// rotation vector, read back as the matrix the library built), and the camera ends at the
/// second goal.
#[test]
fn a_tour_moves_on_by_goal_distance_as_the_in_process_loop() {
    let sc = paper();
    let mut lp = twin(&sc);
    let server = Serve::paper(&[]);
    let mut client = server.connect();
    let dt = sc.dt;
    let second =
        Pose::from_rotation_vector(Vector3::new(0.05, -0.1, -1.25), Vector3::new(0.0, 0.0, 0.8));
    let tolerance = PoseDistance {
        position: 1e-3,
        rotation: 0.1f64.to_radians(),
    };
    let mut g_co = sc.g_co0;
    let mut moved_at = None;
    let mut arrived_at = None;
    for k in 0..3000 {
        let d = client.ok(r#"{"goal_distance": null}"#);
        let local = lp.goal_distance();
        assert_eq!(d["position"].as_f64(), Some(local.position), "{k}");
        assert_eq!(d["rotation"].as_f64(), Some(local.rotation), "{k}");
        if local.within(&tolerance) {
            if moved_at.is_some() {
                arrived_at = Some(k);
                break;
            }
            let request =
                r#"{"set_goal": {"p": [0.05, -0.1, -1.25], "xi_theta": [0.0, 0.0, 0.8]}}"#;
            assert_eq!(client.ok(request), serde_json::Value::Null);
            lp.set_goal(second).unwrap();
            moved_at = Some(k);
            assert_eq!(pose_of(&client.ok(r#"{"goal": null}"#)), second);
        }
        let t = k as f64 * dt;
        let features = sc.camera.project(&g_co);
        let ok = client.ok(&period("step", t, &features));
        let out = lp.step(t, &features).unwrap();
        assert_eq!(
            bits(&numbers(&ok["v_wc"])),
            bits(out.v_wc.as_slice()),
            "{k}"
        );
        g_co = se3::exp(&(-out.v_wc * dt)).compose(&g_co);
    }
    let moved_at = moved_at.expect("the tour reached its first goal");
    let arrived_at = arrived_at.expect("the tour reached its second goal");
    assert!(
        (375..750).contains(&moved_at),
        "moved on at period {moved_at}"
    );
    assert!(arrived_at > moved_at + 100, "arrived at {arrived_at}");
    let e = second.inverse_compose(&g_co);
    assert!(e.p.norm() < 2e-3, "{} m from the second goal", e.p.norm());
}

/// A client's loop is its own: the next client starts at the scenario's loop, whatever the
/// first did (periods, a new goal, a new estimate).
#[test]
fn two_clients_in_sequence_get_independent_loops() {
    let sc = paper();
    let server = Serve::paper(&[]);
    let features = sc.camera.project(&sc.g_co0);
    let first_period = twin(&sc).step(0.0, &features).unwrap();
    {
        let mut a = server.connect();
        for k in 0..20 {
            a.ok(&period("step", k as f64 * sc.dt, &features));
        }
        a.ok(r#"{"set_goal": {"p": [0.0, 0.0, -1.2], "xi_theta": [0.0, 0.0, 0.3]}}"#);
        a.ok(r#"{"set_estimate": {"p": [0.1, 0.1, -1.3], "xi_theta": [0.0, 0.0, 0.0]}}"#);
    }
    let mut b = server.connect();
    assert_eq!(pose_of(&b.ok(r#"{"goal": null}"#)), sc.g_cd_f);
    assert_eq!(pose_of(&b.ok(r#"{"estimate": null}"#)), sc.g_bar0);
    // t = 0 again: a loop that had seen the first client's periods would refuse it.
    let ok = b.ok(&period("step", 0.0, &features));
    assert_eq!(
        bits(&numbers(&ok["v_wc"])),
        bits(first_period.v_wc.as_slice())
    );
}

/// `info` states the scenario as the file gives it.
#[test]
fn info_describes_the_scenario_and_the_protocol() {
    let server = Serve::paper(&["--idle-timeout", "7.5"]);
    let mut client = server.connect();
    let info = client.ok(r#"{"info": null}"#);
    assert_eq!(info["protocol"].as_u64(), Some(u64::from(PROTOCOL_VERSION)));
    assert_eq!(info["protocol"].as_u64(), Some(1));
    assert_eq!(info["name"], "paper-simulation");
    assert_eq!(info["dt"].as_f64(), Some(0.002));
    assert_eq!(info["points"].as_u64(), Some(4));
    assert_eq!(info["law"], "rhc");
    assert_eq!(info["model"], "visual_servo");
    assert_eq!(info["planner"], true);
    assert_eq!(info["steps"].as_u64(), Some(750));
    assert_eq!(info["duration"].as_f64(), Some(1.5));
    assert_eq!(info["max_line_bytes"].as_u64(), Some(1 << 20));
    assert_eq!(info["idle_timeout"].as_f64(), Some(7.5));
    assert_eq!(numbers(&info["camera"]["intrinsics"]), [1000.0, 1000.0]);
    assert_eq!(info["camera"]["fov"]["x_min"].as_f64(), Some(-240.0));
    assert_eq!(info["camera"]["fov"]["y_max"].as_f64(), Some(320.0));
    let points: Vec<Vec<f64>> = info["camera"]["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(numbers)
        .collect();
    assert_eq!(
        points,
        [
            [0.05, 0.05, 0.0],
            [-0.05, 0.05, 0.0],
            [-0.05, -0.05, 0.0],
            [0.05, -0.05, 0.05]
        ]
    );
    let start = Pose::from_rotation_vector(Vector3::new(0.2, 0.2, -1.35), Vector3::zeros());
    assert_eq!(pose_of(&info["g_co0"]), start);
    assert_eq!(pose_of(&info["g_bar0"]), start);
    let goal = Pose::from_rotation_vector(
        Vector3::new(-0.22, -0.31, -1.35),
        Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
    );
    assert_eq!(pose_of(&info["g_cd_f"]), goal);
    assert_eq!(info["waypoints"].as_array().map(Vec::len), Some(0));
    // `{}` is also no argument.
    assert_eq!(client.ok(r#"{"info": {}}"#), info);
}

/// A solver failure (an image of 1e300 px) is the library's, passed through; the loop then
/// answers `needs_reset` until `reset`, after which it solves again, as in-process.
#[test]
fn a_solver_failure_is_passed_through_and_reset_recovers() {
    let sc = paper();
    let mut lp = twin(&sc);
    let server = Serve::paper(&[]);
    let mut client = server.connect();
    let wild = Features::from_slice(&[1e300; 8]).unwrap();
    let local = lp.step(0.0, &wild).unwrap_err();
    let (kind, message) = client.error(&period("step", 0.0, &wild));
    assert_eq!(kind, "non_finite");
    assert_eq!(message, local.to_string());
    assert!(message.contains("non-finite"), "{message}");
    let good = sc.camera.project(&sc.g_co0);
    let local = lp.step(0.002, &good).unwrap_err();
    let (kind, message) = client.error(&period("step", 0.002, &good));
    assert_eq!((kind.as_str(), message), ("needs_reset", local.to_string()));
    assert_eq!(client.ok(r#"{"reset": null}"#), serde_json::Value::Null);
    lp.law_mut().reset();
    let out = lp.step(0.004, &good).unwrap();
    let ok = client.ok(&period("step", 0.004, &good));
    assert_eq!(bits(&numbers(&ok["v_wc"])), bits(out.v_wc.as_slice()));
}

/// `--once`: the program exits 0 when its first client leaves, and says so on stderr.
#[test]
fn once_exits_after_the_first_client() {
    let mut server = Serve::paper(&["--once"]);
    {
        let mut client = server.connect();
        client.ok(r#"{"info": null}"#);
    }
    let status = server.wait(Duration::from_secs(10));
    assert_eq!(status.code(), Some(0));
    let stderr = server.stderr();
    assert!(
        stderr.contains(": 1 requests, closed by the client"),
        "{stderr}"
    );
}

/// SIGINT with a client connected: the client is told `shutdown`, the program exits 0.
#[test]
fn sigint_ends_the_server_cleanly_and_tells_the_client() {
    let mut server = Serve::paper(&[]);
    let mut client = server.connect();
    client.ok(r#"{"info": null}"#);
    server.signal("INT");
    let reply = client.reply().expect("the shutdown reply");
    assert_eq!(
        error_of(&reply),
        Some((
            "shutdown".into(),
            "the server is stopping: closing the connection".into()
        ))
    );
    assert!(client.closed());
    assert_eq!(server.wait(Duration::from_secs(10)).code(), Some(0));
    let stderr = server.stderr();
    assert!(
        stderr.ends_with("pvfc-serve: stopped by SIGINT\n"),
        "{stderr}"
    );
}

/// SIGTERM with no client: the program exits 0.
#[test]
fn sigterm_ends_an_idle_server() {
    let mut server = Serve::paper(&[]);
    server.signal("TERM");
    assert_eq!(server.wait(Duration::from_secs(10)).code(), Some(0));
    assert_eq!(server.stderr(), "pvfc-serve: stopped by SIGTERM\n");
}

/// A scenario that cannot be read, an address that cannot be bound, a bad timeout: one
/// line on stderr and a non-zero exit, nothing on stdout.
#[test]
fn bad_arguments_are_one_line_and_a_nonzero_exit() {
    let run = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_pvfc-serve"))
            .args(args)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8(out.stdout).unwrap(),
            String::from_utf8(out.stderr).unwrap(),
        )
    };
    let (code, stdout, stderr) = run(&["/nonexistent/scenario.toml"]);
    assert_eq!((code, stdout.as_str()), (Some(2), ""));
    assert!(
        stderr.starts_with("pvfc-serve: /nonexistent/scenario.toml"),
        "{stderr}"
    );
    assert_eq!(stderr.lines().count(), 1, "{stderr}");

    let paper = paper_path();
    let paper = paper.to_str().unwrap();
    let (code, stdout, stderr) = run(&[paper, "--listen", "not-an-address"]);
    assert_eq!((code, stdout.as_str()), (Some(1), ""));
    assert!(
        stderr.starts_with("pvfc-serve: not-an-address: cannot listen: "),
        "{stderr}"
    );
    assert_eq!(stderr.lines().count(), 1, "{stderr}");

    for bad in ["0", "-1", "nan", "1e9", "soon"] {
        let (code, stdout, stderr) = run(&[paper, &format!("--idle-timeout={bad}")]);
        assert_eq!((code, stdout.as_str()), (Some(2), ""), "{bad}: {stderr}");
        assert!(stderr.contains("--idle-timeout"), "{bad}: {stderr}");
    }
}

/// SIGINT during a long initial solve (2000 stages over a fixed 10 s horizon, seconds of
/// work) stops the solve: the client is told `stopped` with the library's message, then
/// `shutdown`, and the program exits 0.
#[test]
fn sigint_stops_a_long_initial_solve() {
    let text = std::fs::read_to_string(paper_path()).unwrap();
    let long = text
        .replace("horizon = 0.04 ", "horizon = 10.0 ")
        .replace("alpha = 10.0 ", "alpha = 0.0 ")
        .replace("n = 10 ", "n = 2000 ")
        .replace("init_kmax = 50", "init_kmax = 300");
    let rhc = pvfc_sim::Scenario::from_toml(&long, "long", &Default::default())
        .unwrap()
        .rhc;
    assert_eq!(
        (rhc.n, rhc.tf, rhc.alpha, rhc.init_kmax),
        (2000, 10.0, 0.0, 300)
    );
    let path =
        std::env::temp_dir().join(format!("pvfc-serve-long-start-{}.toml", std::process::id()));
    std::fs::write(&path, long).unwrap();
    let mut server = Serve::start(&path, &[]);
    let sc = paper();
    let mut client = server.connect();
    client.send(format!("{}\n", period("step", 0.0, &sc.camera.project(&sc.g_co0))).as_bytes());
    std::thread::sleep(Duration::from_millis(200));
    server.signal("INT");
    let (kind, message) = error_of(&client.reply().expect("the stopped period")).unwrap();
    assert_eq!(kind, "stopped", "{message}");
    assert!(
        message.starts_with("receding-horizon controller: "),
        "{message}"
    );
    assert_eq!(error_of(&client.reply().unwrap()).unwrap().0, "shutdown");
    assert!(client.closed());
    assert_eq!(server.wait(Duration::from_secs(10)).code(), Some(0));
    let _ = std::fs::remove_file(&path);
}

/// SIGINT while the server is blocked writing to a client that reads no replies (the
/// default idle timeout, 60 s, would hold it a minute): it ends within seconds, exit 0.
#[test]
fn sigint_ends_the_server_while_a_client_reads_no_replies() {
    let mut server = Serve::paper(&[]);
    let c = server.connect();
    let mut writer = c.stream.try_clone().unwrap();
    let flood = std::thread::spawn(move || {
        let request = b"{\"info\": null}\n".repeat(20_000);
        let _ = std::io::Write::write_all(&mut writer, &request);
    });
    // Long enough for the replies to fill the socket buffers.
    std::thread::sleep(Duration::from_millis(1500));
    let signalled = std::time::Instant::now();
    server.signal("INT");
    assert_eq!(server.wait(Duration::from_secs(5)).code(), Some(0));
    assert!(
        signalled.elapsed() < Duration::from_secs(2),
        "{:?}",
        signalled.elapsed()
    );
    let stderr = server.stderr();
    assert!(
        stderr.contains("requests, closed: the server is stopping"),
        "{stderr}"
    );
    drop(c);
    flood.join().unwrap();
}

/// `info` lists a scenario's waypoints as the file states them (the server does not apply
/// them): `waypoints-reached.toml`'s two, each taken once the goal before is within 1 mm
/// and 0.1 degree, the rotation in radians as `goal_distance` gives it; no `at`.
#[test]
fn info_lists_waypoints_taken_on_reaching_with_their_tolerance() {
    let path = paper_path().with_file_name("waypoints-reached.toml");
    let sc = Scenario::load(&path, &Overrides::default()).unwrap();
    let info = serde_json::to_value(Info::new(&sc, &Limits::default())).unwrap();
    let waypoints = info["waypoints"].as_array().unwrap();
    assert_eq!(waypoints.len(), 2);
    for w in waypoints {
        assert!(w.get("at").is_none(), "{w}");
        assert_eq!(w["reached_within"]["position"], 1e-3);
        assert_eq!(w["reached_within"]["rotation"], 0.1f64.to_radians());
    }
    // The last goal is the start pose, as the file writes it.
    let start = Pose::from_rotation_vector(Vector3::new(0.2, 0.2, -1.35), Vector3::zeros());
    assert_eq!(pose_of(&waypoints[1]["g_cd"]), start);
}

/// Requests sent ahead of their replies, far more than one read of the server's takes (so
/// that lines straddle its reads): every line is answered, once, in order. The writer is a
/// thread of its own, since a client that writes all before reading would fill both
/// directions' buffers.
#[test]
fn pipelined_requests_are_answered_in_order() {
    let server = Serve::paper(&[]);
    let mut client = server.connect();
    let (ask, bad) = (r#"{"goal_distance": null}"#, r#"{"no_such_request": 1}"#);
    let lines = 20_000;
    let mut text = String::new();
    for i in 0..lines {
        text.push_str(if i % 3 == 2 { bad } else { ask });
        text.push_str(if i % 2 == 0 { "\n" } else { "\r\n" });
    }
    assert!(text.len() > 4 * 64 * 1024, "{} bytes", text.len());
    let mut writer = client.stream.try_clone().unwrap();
    let sending = std::thread::spawn(move || {
        use std::io::Write;
        writer.write_all(text.as_bytes()).unwrap();
    });
    let start = 0.4365f64.sqrt();
    for i in 0..lines {
        let reply = client.reply().expect("a reply to every line");
        if i % 3 == 2 {
            let (kind, _) = error_of(&reply).unwrap_or_else(|| panic!("line {i}: {reply}"));
            assert_eq!(kind, "invalid_request", "line {i}");
        } else {
            let position = reply["ok"]["position"].as_f64();
            assert!(
                position.is_some_and(|p| (p - start).abs() < 1e-15),
                "line {i}: {reply}"
            );
        }
    }
    sending.join().unwrap();
    // Nothing more: the next request gets its own reply, not a late one of the above.
    let info = client.ok(r#"{"info": null}"#);
    assert_eq!(info["protocol"], PROTOCOL_VERSION, "{info}");
}
