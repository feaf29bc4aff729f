//! The visual feedback loop of a scenario file as a TCP service: `pvfc-serve`.
//!
//! # Why
//!
//! The controller library (`pvfc`) runs in a Rust program, behind the C interface
//! (`pvfc-capi`) or in Python (`pvfc`). A program that is none of these (a ROS node in any
//! of its languages, a LabVIEW VI, a MATLAB or shell script, a PLC's TCP block) needs a
//! binding before it can close the loop. This crate is the application layer over the
//! same core that needs none: `pvfc-serve SCENARIO.toml` builds the scenario's control
//! loop exactly as `pvfc simulate` does ([`pvfc_sim::control::visual_loop`]) and serves it
//! over TCP, one JSON request per line, one JSON reply per line. The client sends the
//! measured image, the server answers the camera velocity to command; the client's robot
//! executes it and the client says what it executed. (OpEn offers its solvers the same
//! way, a TCP server beside the library.)
//!
//! ```text
//! pvfc-serve SCENARIO.toml [--listen 127.0.0.1:7878] [--once] [--idle-timeout 60]
//! ```
//!
//! It prints `listening on ADDR` (the bound address: `--listen 127.0.0.1:0` takes a free
//! port) on stdout once it accepts clients, then a line per connection on stderr. It
//! serves one client at a time; a client that connects meanwhile waits (the system queues
//! it) until the one before it leaves. **Each connection gets a new loop**, built from the
//! scenario afresh: nothing of one client's periods, goal or estimate reaches the next.
//! `--once` exits after the first client's connection ends. SIGINT (Ctrl-C) or SIGTERM ends
//! the server within 20 ms, or at once during a long initial solve, which it stops: a
//! connected client is told (`shutdown`), and the program exits 0 (a second signal while
//! it stops ends it at once, exit 1). A scenario or command line it refuses is one line on
//! stderr and exit 2; an address it cannot bind, exit 1. The scenario's sensor and plant
//! tables (noise, latency, saturation) and its `target.waypoints` are the simulator's and
//! are not applied: the client is the camera and the robot, and moves the goal itself
//! (`set_goal`).
//!
//! # The protocol (version 1)
//!
//! A request is one line of JSON (UTF-8, ended by `\n`; a `\r` before it is dropped): an
//! object of one key, the request's name, whose value is its argument. Every request line
//! gets exactly one reply line, in order: `{"ok": RESULT}` or
//! `{"error": {"kind": KIND, "message": MESSAGE}}`. Requests may be sent ahead of their
//! replies (pipelined).
//!
//! | request | argument | `ok` |
//! | --- | --- | --- |
//! | `command` | `{"t": s, "features": [fx1, fy1, ..., fxn, fyn]}` | a period, below |
//! | `commit` | `{"v_wc": [vx, vy, vz, wx, wy, wz]}` | `null` |
//! | `step` | as `command` | a period: `command`, then `commit` of its `v_wc` |
//! | `skip` | as `commit` | `null` |
//! | `set_estimate` | a pose | `null` |
//! | `set_goal` | a pose | `null` |
//! | `goal` | `null` | the goal, a pose |
//! | `estimate` | `null` | the observer's estimate `gbar`, a pose |
//! | `goal_distance` | `null` | `{"position": m, "rotation": rad}` |
//! | `reset` | `null` | `null` |
//! | `info` | `null` | the scenario and the server, below |
//!
//! A request without argument also takes `{}`. The calls are the library's
//! [`VisualFeedbackLoop`](pvfc::controller::VisualFeedbackLoop) methods of the same names
//! (`reset` is the law's, `law_mut().reset()`: after a solver failure the next command
//! solves afresh, the estimate and the plan kept), with their rules: one `command` and one
//! `commit` per period, in turn (or one `step`, or one `skip` for a period without an
//! image), `t` advancing by the scenario's `dt` (`info.dt`) and never going back;
//! `set_estimate` and `set_goal` between a commit and the next command. The units and
//! frames are the library's: features in px centred on the optical axis, two per target
//! point in the scenario's order; `v_wc` the camera's body velocity `[v; w]` in m/s and
//! rad/s in its own frame; a pose `g_co` maps the target's coordinates into the camera's
//! (docs/notes/conventions.md).
//!
//! **Poses.** A reply writes a pose as the rotation matrix row by row and the translation
//! in m, `{"r": [[r11, r12, r13], [r21, r22, r23], [r31, r32, r33]], "p": [x, y, z]}`, the
//! numbers the library holds (sent back, it is the same pose to the bit). A request gives
//! a pose so, or as the scenario files write one, `{"p": [x, y, z], "xi_theta": [..3]}`
//! (the rotation vector, axis times angle in rad), which the server turns into a matrix
//! as the scenario reader does.
//!
//! **A period's reply** (`command`, `step`):
//!
//! ```json
//! {"ok": {"v_wc": [6], "u": [12], "v_cd": [6], "g_cd": POSE, "f_bar": [2n],
//!         "solver": {"t": s, "horizon": s, "optimality": .., "residual": ..,
//!                    "gmres_residual": .., "gmres_iterations": k},
//!         "planner": {"status": "moving", "time": s, "phi": .., "gradient_norm": ..,
//!                     "fov_margin": px, "min_fov_margin": px, "max_abs_eta": ..,
//!                     "stalled_since": null}}}
//! ```
//!
//! `v_wc` is the velocity to hold over the period (eq. (16)); `u = [u_c; u_e]` the error
//! system's input; `v_cd` and `g_cd` the reference's velocity and pose at the period's
//! start; `f_bar` the image the observer predicted. `solver` is the receding-horizon
//! solver's health (`null` for the passivity law); `planner` the plan's report at the
//! period's end (`null` with a constant target), its `status` `"moving"`, `"converged"` or
//! `"stalled"` (then `stalled_since` is when). Numbers are written so that they read back
//! to the same `f64` (serde_json's shortest round trip; it reads them exactly too), so a
//! client gets the library's values to the bit. A figure that is not finite would be
//! `null`.
//!
//! **`info`** answers `protocol` ([`PROTOCOL_VERSION`]), the scenario's `name` and
//! `description`, `dt`, `points` (the count; `features` has twice as many values), `law`
//! (`"rhc"` or `"passivity"`), `model`, `planner` (true or false), `camera`
//! (`intrinsics`, `fov`, `points`: what a client needs to simulate the image), `g_bar0`,
//! `g_cd_f`, `waypoints` (`[{"at": s, "g_cd": POSE}]`, or `"reached_within": {"position": m,
//! "rotation": rad}` in place of `at`; not applied), `g_co0`, `duration`
//! and `steps` (the true start and the length of `pvfc simulate`'s run, for a client that
//! simulates the camera), and the server's `max_line_bytes` and `idle_timeout` (s).
//!
//! # Errors
//!
//! A refused request changes nothing, and the connection goes on, except for the four
//! kinds marked *closes*, after which the server closes the connection and serves the next
//! client. The message is one line naming the field, the value and why, e.g.
//! `step.features: 7 values, not 8 (x, y for each of the camera's 4 points, px)`.
//!
//! | `kind` | when |
//! | --- | --- |
//! | `invalid_json` | the line is not JSON (a number beyond `f64` such as `1e999`, `NaN`, nesting deeper than 128, bytes that are not UTF-8); serde_json's message with the column |
//! | `invalid_request` | JSON, but not a request: not an object of one key, an unknown name, a missing, unknown or mistyped field, an array of the wrong length, a pose with both or neither rotation |
//! | `line_too_long` | *closes*: more than `max_line_bytes` (1 MiB) without a newline |
//! | `incomplete_line` | *closes*: the client ended its side in the middle of a line (the reply reaches a client that closed only its writing side) |
//! | `timeout` | *closes*: no complete line within `idle_timeout` of the connection or of the previous reply |
//! | `shutdown` | *closes*: the server is stopping |
//! | `internal` | *closes*: a bug (a panic, caught and logged on stderr) |
//!
//! The library's refusals are passed through with the library's own message and leave the
//! loop as the library leaves it: `out_of_order` (command and commit do not alternate,
//! or a `set_goal`, `set_estimate` or `skip` between them), `time_went_backwards`,
//! `invalid_pose` (not a rotation, the target on the other side of the image plane, a new
//! goal whose image leaves the view), `invalid_argument`, and the solver's and the
//! observer's failures: `non_finite`, `diverged`, `initial_solve_failed`, `saddle_start`,
//! `needs_reset` (the law failed before: send `reset`), `stopped`, `invalid_state`,
//! `observer_failed` (give a new estimate), `planner_failed`. They are the C interface's
//! status codes in lower case ([`ErrorKind`]). Any error from a `command` or `step` means:
//! hold the robot still.
//!
//! # Limits
//!
//! Nothing a client sends is held without bound: a line is read up to
//! [`MAX_LINE_BYTES`] (1 MiB; a command of 16 points is under 1 KiB), a line must be
//! complete within the idle timeout ([`IDLE_TIMEOUT`], 60 s, `--idle-timeout`; a client
//! that never sends, or sends a byte at a time, holds the server no longer), a reply that
//! cannot be written within it (a client that never reads) ends the connection, and after
//! a refusal that closes, what the client still sends is read and dropped for at most 1 s
//! and 16 MiB so that the refusal reaches it. A request's JSON is parsed into a
//! `serde_json::Value` of that line (its nesting limited to 128 by serde_json) before it
//! is checked.
//!
//! **Allocation.** The socket layer allocates per message: the parsed request, the
//! messages of refusals, and the reply while its buffer grows. The control update itself
//! (the loop's `command`, `commit`, `skip`, `set_goal`) allocates nothing, as in-process;
//! the loop, with its solver workspace, is allocated once per connection. Requests are
//! answered on one thread, one at a time; replies go out with `TCP_NODELAY`, so a
//! request-reply round trip costs no Nagle delay (README's measurement, with
//! `examples/round_trip.rs`: a median `step` of 44 µs over loopback against 12 µs
//! in-process, on a shared 2-core machine).
//!
//! # Embedding
//!
//! [`Server`] is the program's loop ([`Server::bind`], [`Server::serve`] with a stop
//! flag); [`Session`] is one client's loop over lines, usable without a socket
//! ([`Session::handle`]: a line in, a line appended to a buffer).
//!
//! ```
//! use pvfc_server::{Info, Limits, Session};
//! use pvfc_sim::{Overrides, Scenario};
//!
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper-simulation.toml");
//! let scenario = Scenario::load(path.as_ref(), &Overrides::default())?;
//! let info = Info::new(&scenario, &Limits::default());
//! let mut session = Session::new(&scenario, &info)?;
//! let mut reply = Vec::new();
//! session.handle(br#"{"goal_distance": null}"#, &|| false, &mut reply);
//! assert!(reply.starts_with(br#"{"ok":{"position":0.66"#) && reply.ends_with(b"}}\n"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod protocol;
pub mod server;
pub mod session;

pub use protocol::{ErrorKind, PROTOCOL_VERSION, Refusal, Request};
pub use server::{BindError, Connection, End, IDLE_TIMEOUT, Limits, MAX_LINE_BYTES, Server};
pub use session::{Info, Session};
