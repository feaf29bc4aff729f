//! Hostile input: every malformed request is one error line with its kind and a message
//! naming the field, the value and why, and the connection goes on; what cannot go on (a
//! line past the limit, a line cut by the client, a client that never sends) is one error
//! line and a closed connection; and after each the server serves a new client.

mod common;

use std::io::Write;
use std::net::TcpStream;
use std::time::{Duration, Instant};

use common::*;
use pvfc::nalgebra::Vector3;
use pvfc::se3::Pose;

/// The paper's start image, as a JSON array.
fn start_features() -> String {
    let sc = paper();
    serde_json::to_string(sc.camera.project(&sc.g_co0).as_slice()).unwrap()
}

/// The server answers `info` on a new connection: it survived what came before.
fn still_serves(server: &Serve) {
    let mut c = server.connect();
    assert_eq!(c.ok(r#"{"info": null}"#)["name"], "paper-simulation");
}

/// Malformed requests, each refused with its kind and its exact message, on one
/// connection that keeps working between them.
#[test]
fn malformed_requests_are_refused_by_field_value_and_reason() {
    let f = start_features();
    let server = Serve::paper(&[]);
    let mut c = server.connect();
    let requests = ["the requests are command, commit, step, skip, set_estimate, set_goal, goal, \
         estimate, goal_distance, reset, info"; 1][0];
    let cases: Vec<(String, &str, String)> = vec![
        // Not JSON.
        ("nope".into(), "invalid_json", "not JSON: expected ident at line 1 column 2".into()),
        (r#"{"step": "#.into(), "invalid_json", "not JSON: EOF while parsing a value at line 1 column 9".into()),
        ("".into(), "invalid_json", "not JSON: EOF while parsing a value at line 1 column 0".into()),
        (
            format!(r#"{{"step": {{"t": NaN, "features": {f}}}}}"#),
            "invalid_json",
            "not JSON: expected value at line 1 column 16".into(),
        ),
        (
            format!(r#"{{"step": {{"t": 1e999, "features": {f}}}}}"#),
            "invalid_json",
            "not JSON: number out of range at line 1 column 20".into(),
        ),
        (
            r#"{"commit": {"v_wc": [0, 0, -Infinity, 0, 0, 0]}}"#.into(),
            "invalid_json",
            "not JSON: invalid number at line 1 column 29".into(),
        ),
        ("[".repeat(100_000), "invalid_json", "not JSON: recursion limit exceeded at line 1 column 128".into()),
        // Not a request.
        (
            "[1, 2]".into(),
            "invalid_request",
            r#"a request is an object of one key, its name ({"info": null}); got [1,2] (an array)"#.into(),
        ),
        (
            r#""info""#.into(),
            "invalid_request",
            r#"a request is an object of one key, its name ({"info": null}); got "info" (a string)"#.into(),
        ),
        (
            "{}".into(),
            "invalid_request",
            r#"a request is an object of one key, its name ({"info": null}); got 0 keys"#.into(),
        ),
        (
            r#"{"info": null, "reset": null}"#.into(),
            "invalid_request",
            r#"a request is an object of one key, its name ({"info": null}); got 2 keys"#.into(),
        ),
        (
            r#"{"stepp": {}}"#.into(),
            "invalid_request",
            format!(r#"unknown request "stepp"; {requests}"#),
        ),
        (
            format!(r#"{{"{}": null}}"#, "x".repeat(5000)),
            "invalid_request",
            format!(r#"unknown request "{}...; {requests}"#, "x".repeat(39)),
        ),
        // Wrong shapes and types.
        (
            r#"{"info": 5}"#.into(),
            "invalid_request",
            r#"info: 5 is a number, not null (info takes no argument: {"info": null})"#.into(),
        ),
        (
            "{\"step\": [0, 1]}".into(),
            "invalid_request",
            r#"step: [0,1] is an array, not an object {"t": s, "features": [x, y per point, px]}"#.into(),
        ),
        (
            format!(r#"{{"step": {{"features": {f}}}}}"#),
            "invalid_request",
            r#"step: no field "t" (the period's time, s); step has "t" (s) and "features" (x, y per point, px)"#.into(),
        ),
        (
            r#"{"command": {"t": 0}}"#.into(),
            "invalid_request",
            r#"command: no field "features" (the measured image, x, y per point, px); command has "t" (s) and "features" (x, y per point, px)"#.into(),
        ),
        (
            format!(r#"{{"step": {{"t": 0, "features": {f}, "dt": 0.002}}}}"#),
            "invalid_request",
            r#"step: unknown field "dt"; step has "t" (s) and "features" (x, y per point, px)"#.into(),
        ),
        (
            format!(r#"{{"step": {{"t": "NaN", "features": {f}}}}}"#),
            "invalid_request",
            r#"step.t: "NaN" is a string, not a number"#.into(),
        ),
        (
            r#"{"step": {"t": 0, "features": [1, 2, 3, 4, 5, 6, 7]}}"#.into(),
            "invalid_request",
            "step.features: 7 values, not 8 (x, y for each of the camera's 4 points, px)".into(),
        ),
        (
            r#"{"step": {"t": 0, "features": [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]}}"#.into(),
            "invalid_request",
            "step.features: 10 values, not 8 (x, y for each of the camera's 4 points, px)".into(),
        ),
        (
            r#"{"step": {"t": 0, "features": [1, 2, 3, true, 5, 6, 7, 8]}}"#.into(),
            "invalid_request",
            "step.features[3]: true is a boolean, not a number".into(),
        ),
        (
            r#"{"step": {"t": 0, "features": "1, 2"}}"#.into(),
            "invalid_request",
            r#"step.features: "1, 2" is a string, not an array of 8 numbers (x, y for each of the camera's 4 points, px)"#.into(),
        ),
        (
            r#"{"commit": {"v_wc": [0, 0, 0, 0, 0]}}"#.into(),
            "invalid_request",
            "commit.v_wc: 5 values, not 6 (the camera's body velocity [v; w], m/s and rad/s)".into(),
        ),
        (
            r#"{"skip": {"v_wc": [0, 0, null, 0, 0, 0]}}"#.into(),
            "invalid_request",
            "skip.v_wc[2]: null is null, not a number".into(),
        ),
        (
            r#"{"commit": [0, 0, 0, 0, 0, 0]}"#.into(),
            "invalid_request",
            r#"commit: [0,0,0,0,0,0] is an array, not an object {"v_wc": [v; w]}"#.into(),
        ),
        // Poses.
        (
            r#"{"set_goal": {"p": [0, 0, -1]}}"#.into(),
            "invalid_request",
            r#"set_goal: no rotation: give "r" (the rotation matrix, 3 rows of 3) or "xi_theta" (the rotation vector, rad)"#.into(),
        ),
        (
            r#"{"set_goal": {"xi_theta": [0, 0, 0]}}"#.into(),
            "invalid_request",
            r#"set_goal: no field "p" (the translation, m); set_goal has "p" (m) and one of "r" (3 rows of 3) or "xi_theta" (rad)"#.into(),
        ),
        (
            r#"{"set_goal": {"p": [0, 0, -1], "xi_theta": [0, 0, 0], "r": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}}"#.into(),
            "invalid_request",
            r#"set_goal: both "r" and "xi_theta": give the rotation one way"#.into(),
        ),
        (
            r#"{"set_estimate": {"p": [0, 0, -1], "r": [[1, 0, 0], [0, 1, 0]]}}"#.into(),
            "invalid_request",
            "set_estimate.r: 2 rows, not 3 (the rotation matrix, row by row)".into(),
        ),
        (
            r#"{"set_estimate": {"p": [0, 0, -1], "r": [[1, 0, 0], [0, 1, 0], [0, 0, "1"]]}}"#.into(),
            "invalid_request",
            r#"set_estimate.r[2][2]: "1" is a string, not a number"#.into(),
        ),
        (
            r#"{"set_estimate": {"p": [0, 0], "xi_theta": [0, 0, 0]}}"#.into(),
            "invalid_request",
            "set_estimate.p: 2 values, not 3 (the translation, m)".into(),
        ),
        (
            r#"{"set_goal": {"p": [0, 0, -1], "xi_theta": [0, 0, 0], "q": 1}}"#.into(),
            "invalid_request",
            r#"set_goal: unknown field "q"; set_goal has "p" (m) and one of "r" (3 rows of 3) or "xi_theta" (rad)"#.into(),
        ),
        (
            "{\"set_goal\": 3}".into(),
            "invalid_request",
            r#"set_goal: 3 is a number, not an object {"p": [3], "r": [[3], [3], [3]]} or {"p": [3], "xi_theta": [3]}"#.into(),
        ),
    ];
    let mut wrong = Vec::new();
    for (request, kind, message) in &cases {
        let (k, m) = c.error(request);
        if (k.as_str(), &m) != (*kind, message) {
            wrong.push(format!(
                "request {request:.80}\n  got {k}: {m}\n  not {kind}: {message}"
            ));
        }
        // Each refusal leaves the connection serving.
        assert_eq!(
            c.ok(r#"{"goal_distance": null}"#)
                .as_object()
                .unwrap()
                .len(),
            2
        );
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    // Bytes that are not UTF-8.
    c.send(b"{\"info\": \xff\xfe}\n");
    let (kind, message) = error_of(&c.reply().unwrap()).unwrap();
    assert_eq!(kind, "invalid_json");
    assert_eq!(message, "not JSON: expected value at line 1 column 10");
    // A refused request changed nothing: the loop's first period is still to come at t = 0.
    let sc = paper();
    let out = twin(&sc).step(0.0, &sc.camera.project(&sc.g_co0)).unwrap();
    let ok = c.ok(&format!(r#"{{"step": {{"t": 0, "features": {f}}}}}"#));
    assert_eq!(bits(&numbers(&ok["v_wc"])), bits(out.v_wc.as_slice()));
}

/// The library's refusals (calls out of turn, time going back, a pose that is not one, a
/// goal behind the camera or out of view) carry the library's own message, and leave the
/// loop as the library leaves it: the in-process loop given the same calls goes on alike.
#[test]
fn the_librarys_refusals_are_passed_through() {
    let sc = paper();
    let mut lp = twin(&sc);
    let server = Serve::paper(&[]);
    let mut c = server.connect();
    let f0 = sc.camera.project(&sc.g_co0);
    let zero = pvfc::se3::Twist::zeros();
    let check =
        |c: &mut Client, request: String, local: pvfc::controller::ControllerError, kind: &str| {
            let (k, m) = c.error(&request);
            assert_eq!((k.as_str(), m), (kind, local.to_string()), "{request}");
        };
    check(
        &mut c,
        velocity("commit", &zero),
        lp.commit(&zero).unwrap_err(),
        "out_of_order",
    );
    let ok = c.ok(&period("command", 0.01, &f0));
    let out = lp.command(0.01, &f0).unwrap();
    assert_eq!(bits(&numbers(&ok["v_wc"])), bits(out.v_wc.as_slice()));
    check(
        &mut c,
        period("command", 0.012, &f0),
        lp.command(0.012, &f0).unwrap_err(),
        "out_of_order",
    );
    check(
        &mut c,
        period("step", 0.012, &f0),
        lp.step(0.012, &f0).unwrap_err(),
        "out_of_order",
    );
    check(
        &mut c,
        velocity("skip", &zero),
        lp.skip(&zero).unwrap_err(),
        "out_of_order",
    );
    let goal = Pose::from_rotation_vector(Vector3::new(0.0, 0.0, -1.2), Vector3::zeros());
    check(
        &mut c,
        format!(r#"{{"set_goal": {}}}"#, pose_json(&goal)),
        lp.set_goal(goal).unwrap_err(),
        "out_of_order",
    );
    check(
        &mut c,
        format!(r#"{{"set_estimate": {}}}"#, pose_json(&goal)),
        lp.set_estimate(goal).unwrap_err(),
        "out_of_order",
    );
    assert_eq!(
        c.ok(&velocity("commit", &out.v_wc)),
        serde_json::Value::Null
    );
    lp.commit(&out.v_wc).unwrap();
    // Time going back.
    let (k, m) = c.error(&period("step", 0.0, &f0));
    assert_eq!(k, "time_went_backwards");
    assert_eq!(m, lp.step(0.0, &f0).unwrap_err().to_string());
    assert_eq!(
        m,
        "control loop: time t = 0 s is before the previous period's t = 0.01 s"
    );
    // Not a rotation.
    let mut skewed = goal;
    skewed.r[(0, 1)] = 0.1;
    check(
        &mut c,
        format!(r#"{{"set_goal": {}}}"#, pose_json(&skewed)),
        lp.set_goal(skewed).unwrap_err(),
        "invalid_pose",
    );
    // A goal with the target behind the camera, and one with the target out of view.
    let behind = Pose::from_rotation_vector(Vector3::new(0.0, 0.0, 1.2), Vector3::zeros());
    check(
        &mut c,
        format!(r#"{{"set_goal": {}}}"#, pose_json(&behind)),
        lp.set_goal(behind).unwrap_err(),
        "invalid_pose",
    );
    let aside = Pose::from_rotation_vector(Vector3::new(0.6, 0.0, -1.2), Vector3::zeros());
    check(
        &mut c,
        r#"{"set_goal": {"p": [0.6, 0.0, -1.2], "xi_theta": [0, 0, 0]}}"#.into(),
        lp.set_goal(aside).unwrap_err(),
        "invalid_pose",
    );
    check(
        &mut c,
        format!(r#"{{"set_estimate": {}}}"#, pose_json(&behind)),
        lp.set_estimate(behind).unwrap_err(),
        "invalid_pose",
    );
    // The goal and the estimate were kept, and the next period is the in-process one.
    assert_eq!(pose_of(&c.ok(r#"{"goal": null}"#)), sc.g_cd_f);
    let ok = c.ok(&period("step", 0.012, &f0));
    let out = lp.step(0.012, &f0).unwrap();
    assert_eq!(bits(&numbers(&ok["v_wc"])), bits(out.v_wc.as_slice()));
}

/// Line endings and framing: CRLF is one line, two requests in one write are two replies in
/// order, a request split over many writes is one, and a line of exactly the limit is read.
#[test]
fn lines_are_framed_by_newlines_whatever_the_writes() {
    let server = Serve::paper(&[]);
    let mut c = server.connect();
    c.send(b"{\"goal\": null}\r\n");
    assert!(c.reply().unwrap().get("ok").is_some());
    c.send(b"{\"goal_distance\": null}\n{\"info\": null}\n");
    assert!(c.reply().unwrap()["ok"].get("position").is_some());
    assert!(c.reply().unwrap()["ok"].get("protocol").is_some());
    for b in b"{\"info\":\n" {
        c.send(&[*b]);
    }
    assert_eq!(error_of(&c.reply().unwrap()).unwrap().0, "invalid_json");
    for b in b"{\"info\": null}\n" {
        c.send(&[*b]);
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(c.reply().unwrap()["ok"].get("protocol").is_some());
    // Exactly 1 MiB before the newline: JSON with trailing blanks, read and answered.
    let mut line = b"{\"info\": null}".to_vec();
    line.resize(1 << 20, b' ');
    line.push(b'\n');
    c.send(&line);
    assert!(c.reply().unwrap()["ok"].get("protocol").is_some());
}

/// One byte past the limit without a newline: refused, the connection closed, and the
/// server goes on. The same for a longer line that does end in a newline.
#[test]
fn a_line_past_the_limit_is_refused_and_the_connection_closed() {
    let server = Serve::paper(&[]);
    let message =
        "a request line is at most 1048576 bytes; this one is longer: closing the connection";
    let mut c = server.connect();
    c.send(&vec![b'a'; (1 << 20) + 1]);
    let reply = c.reply().expect("the refusal");
    assert_eq!(
        error_of(&reply),
        Some(("line_too_long".into(), message.into()))
    );
    assert!(c.closed());
    still_serves(&server);

    // 3 MiB with a newline at the end, sent from another thread: the server reads no more
    // than its limit before it refuses.
    let mut c = server.connect();
    let mut writer = c.stream.try_clone().unwrap();
    let sending = std::thread::spawn(move || {
        let mut line = vec![b' '; 3 << 20];
        line.push(b'\n');
        // The server stops reading after the refusal; the rest may be refused.
        let _ = writer.write_all(&line);
    });
    let reply = c.reply().expect("the refusal");
    assert_eq!(
        error_of(&reply),
        Some(("line_too_long".into(), message.into()))
    );
    sending.join().unwrap();
    still_serves(&server);
}

/// A client that leaves in the middle of a line: no reply to give when it is gone; one
/// that closes only its side is told `incomplete_line`. The server goes on.
#[test]
fn a_client_that_leaves_mid_line_is_dropped() {
    let server = Serve::paper(&[]);
    {
        let mut c = server.connect();
        c.send(br#"{"step": {"t": 0, "feat"#);
    }
    still_serves(&server);
    let mut c = server.connect();
    c.ok(r#"{"info": null}"#);
    c.send(br#"{"info": nu"#);
    c.half_close();
    let reply = c.reply().expect("the refusal");
    assert_eq!(
        error_of(&reply),
        Some((
            "incomplete_line".into(),
            "the connection ended in the middle of a line (11 bytes with no newline): the line \
             is not run"
                .into()
        ))
    );
    assert!(c.closed());
    // A client that closes between requests gets no reply and closes cleanly.
    let mut c = server.connect();
    c.ok(r#"{"info": null}"#);
    c.half_close();
    assert!(c.closed());
    still_serves(&server);
}

/// A client that never sends, and one that sends a byte at a time too slowly, are told
/// `timeout` after the idle timeout and closed; the waiting client is served next.
#[test]
fn a_silent_or_slow_client_times_out_and_the_next_is_served() {
    let server = Serve::paper(&["--idle-timeout", "0.3"]);
    let message = "no complete request line within 0.3 s: closing the connection";
    let start = Instant::now();
    let mut silent = server.connect();
    // Queued behind the silent client until it is closed.
    let mut next = server.connect();
    let reply = silent.reply().expect("the timeout");
    let waited = start.elapsed();
    assert_eq!(error_of(&reply), Some(("timeout".into(), message.into())));
    assert!(waited >= Duration::from_millis(300), "after {waited:?}");
    assert!(waited < Duration::from_secs(5), "after {waited:?}");
    assert!(silent.closed());
    assert_eq!(next.ok(r#"{"info": null}"#)["name"], "paper-simulation");
    drop(next);

    // A request every 0.2 s keeps a connection (the timeout counts from the last reply).
    let mut c = server.connect();
    for _ in 0..3 {
        std::thread::sleep(Duration::from_millis(200));
        c.ok(r#"{"goal": null}"#);
    }
    // A byte every 0.1 s does not: the line must be complete within the timeout.
    let mut writer = c.stream.try_clone().unwrap();
    let slow = std::thread::spawn(move || {
        let mut sent = 0;
        while sent < 50 && writer.write_all(b" ").is_ok() {
            sent += 1;
            std::thread::sleep(Duration::from_millis(100));
        }
        sent
    });
    let reply = c.reply().expect("the timeout");
    let sent = slow.join().unwrap();
    assert!((2..50).contains(&sent), "{sent} bytes sent");
    assert_eq!(error_of(&reply), Some(("timeout".into(), message.into())));
    still_serves(&server);
}

/// A client that connects and resets at once, and one that sends requests without ever
/// reading the replies: neither stops the server.
#[test]
fn clients_that_reset_or_never_read_do_not_stop_the_server() {
    let mut server = Serve::paper(&["--idle-timeout", "1"]);
    for _ in 0..5 {
        drop(TcpStream::connect(server.addr).unwrap());
    }
    still_serves(&server);
    // 20,000 requests whose replies (about 18 MB, more than the socket buffers hold) are
    // never read: the server's writes block, then time out, and it closes the connection,
    // which the next client's reply shows while this one is still open.
    let c = server.connect();
    let mut writer = c.stream.try_clone().unwrap();
    let flood = std::thread::spawn(move || {
        let request = b"{\"info\": null}\n".repeat(20_000);
        let _ = writer.write_all(&request);
    });
    still_serves(&server);
    flood.join().unwrap();
    drop(c);
    server.signal("TERM");
    assert_eq!(server.wait(Duration::from_secs(10)).code(), Some(0));
    let stderr = server.stderr();
    // The five that reset, the one that never read (its write timed out), the two others.
    assert_eq!(stderr.lines().count(), 9, "{stderr}");
    assert_eq!(
        stderr.matches("0 requests, closed by the client").count(),
        5,
        "{stderr}"
    );
    let unread =
        "requests, closed: a reply could not be written within 1 s (the client reads no replies)";
    assert_eq!(stderr.matches(unread).count(), 1, "{stderr}");
}
