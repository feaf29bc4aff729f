//! Helpers shared by the integration tests of every crate: a deterministic random source,
//! the exact SE(3) exponential for body-frame perturbations, array plumbing, and the
//! counting allocator of the zero-allocation tests ([`alloc_counter`]).
//!
//! Kept independent of the controller library on purpose: the kernel tests check the
//! generated code against mathematics written out here, not against other code of this
//! project.

pub mod alloc_counter;

/// Numbers that break careless code: both zeros, a sign, the ends of the range, a
/// subnormal, NaN and the infinities. The hostile-input property tests draw from these
/// (beside ordinary values of their own).
pub const HOSTILE_NUMBERS: [f64; 10] = [
    0.0,
    -0.0,
    -1.0,
    1e-300,
    f64::MIN_POSITIVE / 4.0,
    1e300,
    f64::MAX,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
];

/// The `[weights]` table of a shipped scenario file (`"paper-simulation"` or
/// `"paper-experiment"`) as the paper model's named parameters: the one place the tests,
/// benchmarks and examples take the paper's weights from, so a parameter added to the
/// model's derivation needs no edit here (it fails, naming the key, until the scenario
/// files give it a value, or it takes its documented default).
pub fn paper_weights(scenario: &str) -> pvfc_kernels::visual_servo::Params {
    weights_with(scenario, &[])
}

/// The `[weights]` table of a shipped scenario file with the values `extra` added by name,
/// as the parameters `T` of a model (a key of no parameter of `T`, or one `T` needs and
/// neither gives, fails naming it).
fn weights_with<T: serde::de::DeserializeOwned>(scenario: &str, extra: &[(&str, f64)]) -> T {
    let path = workspace_root().join(format!("scenarios/{scenario}.toml"));
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: cannot read: {e}", path.display()));
    let table: toml::Table =
        toml::from_str(&text).unwrap_or_else(|e| panic!("{}: not TOML: {e}", path.display()));
    let mut weights = match table.get("weights") {
        Some(toml::Value::Table(w)) => w.clone(),
        _ => panic!("{}: no [weights] table", path.display()),
    };
    for (key, value) in extra {
        weights.insert((*key).to_string(), toml::Value::Float(*value));
    }
    weights
        .try_into()
        .unwrap_or_else(|e| panic!("{}: [weights]: {e}", path.display()))
}

/// Valid parameters of any model the control loop runs, given its parameters' names and
/// domains (`LoopModel::parameter_names`, `parameter_domains`): the paper's simulation
/// weights for the names the paper's model has, and `extra` for each other name (1 where
/// its domain refuses `extra`). A test that runs every model takes them from here, so a
/// model added to the derivations needs no entry in it; for the shipped models they are
/// [`depth_params`] and [`integral_params`] of `extra`.
pub fn params_by_name(names: &[&str], domains: &[pvfc_kernels::Domain], extra: f64) -> Vec<f64> {
    use pvfc_kernels::Parameters;
    use pvfc_kernels::visual_servo::PARAMETER_NAMES as PAPER_NAMES;
    let paper = paper_weights("paper-simulation").to_array();
    names
        .iter()
        .zip(domains)
        .map(
            |(name, domain)| match PAPER_NAMES.iter().position(|p| p == name) {
                Some(i) => paper[i],
                None if domain.admits(extra) => extra,
                None => 1.0,
            },
        )
        .collect()
}

/// The depth model's parameters (`visual_servo_depth`, the paper's model with the cost
/// term `q_dz p_ec,z^2`): the paper's simulation weights, by name, and `q_dz`. The tests of
/// every interface that chooses that model build its parameters here.
pub fn depth_params(q_dz: f64) -> pvfc_kernels::visual_servo_depth::Params {
    weights_with("paper-simulation", &[("q_dz", q_dz)])
}

/// The integral-action model's parameters (`visual_servo_integral`, the paper's model with
/// the states `z = int p_ec dt` and the cost term `q_iz |z|^2`): the paper's simulation
/// weights, by name, and `q_iz`.
pub fn integral_params(q_iz: f64) -> pvfc_kernels::visual_servo_integral::Params {
    weights_with("paper-simulation", &[("q_iz", q_iz)])
}

use nalgebra::{Matrix3, Vector3};
use std::path::{Path, PathBuf};

/// Takes the argument `key=VALUE` out of a command line (the benchmark examples' numeric
/// options): `None` when absent; a value that is not a number ends `program` with exit
/// code 2 and a one-line message.
pub fn take_number_arg(args: &mut Vec<String>, key: &str, program: &str) -> Option<f64> {
    let prefix = format!("{key}=");
    let at = args.iter().position(|a| a.starts_with(&prefix))?;
    let arg = args.remove(at);
    match arg[prefix.len()..].parse() {
        Ok(v) => Some(v),
        Err(_) => {
            eprintln!("{program}: `{arg}` is not {key}=<number>");
            std::process::exit(2)
        }
    }
}

/// Fails a property-test case unless `message` prints as one non-empty line, which is what
/// every error of the project promises an application.
pub fn one_line(
    what: &str,
    message: &impl std::fmt::Display,
) -> Result<(), proptest::test_runner::TestCaseError> {
    let message = message.to_string();
    if message.is_empty() || message.contains('\n') {
        return Err(proptest::test_runner::TestCaseError::fail(format!(
            "{what}: not one line: {message:?}"
        )));
    }
    Ok(())
}

/// How often a property test's cases reached each of `N` outcomes, shared by all cases (a
/// `static`), so that the test can assert that its strategies reach every path.
pub struct Outcomes<const N: usize>([std::sync::atomic::AtomicUsize; N]);

impl<const N: usize> Outcomes<N> {
    /// No outcome yet.
    pub const fn new() -> Self {
        Self([const { std::sync::atomic::AtomicUsize::new(0) }; N])
    }

    /// One more case reached outcome `k`.
    pub fn add(&self, k: usize) {
        self.0[k].fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }

    /// The counts so far.
    pub fn counts(&self) -> [usize; N] {
        self.0
            .each_ref()
            .map(|c| c.load(std::sync::atomic::Ordering::Relaxed))
    }

    /// Prints the counts under `labels` and panics unless every outcome occurred.
    pub fn assert_all_reached(&self, labels: [&str; N]) {
        let counts = self.counts();
        eprintln!("{}: {counts:?}", labels.join(", "));
        assert!(counts.iter().all(|&n| n > 0), "{labels:?}: {counts:?}");
    }
}

impl<const N: usize> Default for Outcomes<N> {
    fn default() -> Self {
        Self::new()
    }
}

/// The seeded runner of the property tests that feed hostile input: `cases` cases from
/// `seed`, unless the environment variables `{prefix}_CASES` and `{prefix}_SEED` ask for a
/// longer hunt. Failures are not persisted to files: the seed reproduces them.
pub fn seeded_runner(prefix: &str, cases: u32, seed: u64) -> proptest::test_runner::TestRunner {
    let env = |name: &str| std::env::var(format!("{prefix}_{name}")).ok();
    let cases = env("CASES").and_then(|v| v.parse().ok()).unwrap_or(cases);
    let seed = env("SEED").and_then(|v| v.parse().ok()).unwrap_or(seed);
    proptest::test_runner::TestRunner::new(proptest::test_runner::Config {
        cases,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(seed),
        ..proptest::test_runner::Config::default()
    })
}

/// Every file below `dir` as `(path inside dir, contents)`, sorted; a file in a folder is
/// named `folder/name` (an output folder's `scenarios/NAME.toml`).
pub fn folder_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let e = e.unwrap();
        let name = e.file_name().to_string_lossy().into_owned();
        if e.path().is_dir() {
            for (n, d) in folder_files(&e.path()) {
                v.push((format!("{name}/{n}"), d));
            }
        } else {
            v.push((name, std::fs::read(e.path()).unwrap()));
        }
    }
    v.sort();
    v
}

/// `program args` run in folder `cwd`, its output captured (a test's program is
/// `env!("CARGO_BIN_EXE_NAME")`).
pub fn run_in(program: &str, cwd: &Path, args: &[&str]) -> std::process::Output {
    std::process::Command::new(program)
        .current_dir(cwd)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("{program} does not run: {e}"))
}

/// Workspace root (the directory holding the root `Cargo.toml`).
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Runs `command` (its stdout discarded, its stderr captured) and waits at most `seconds`
/// for it: its exit status and stderr, or `None` after killing it when it ran longer (a
/// hang, which the command-line tests report as a failure of their own words).
pub fn run_within(
    command: &mut std::process::Command,
    seconds: u64,
) -> Option<(std::process::ExitStatus, String)> {
    use std::process::Stdio;
    use std::time::{Duration, Instant};
    let mut child = command
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{command:?} does not run: {e}"));
    let started = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if started.elapsed() > Duration::from_secs(seconds) {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    Some((status, stderr))
}

/// `program args` run in the current folder, its output captured (the command-line tests'
/// `pvfc(args)`, with `env!("CARGO_BIN_EXE_pvfc")`).
pub fn run(program: &str, args: &[&str]) -> std::process::Output {
    std::process::Command::new(program)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("{program} does not run: {e}"))
}

/// The path of a scenario file shipped in the workspace's `scenarios/`, as an argument.
pub fn scenario_file(name: &str) -> String {
    workspace_root()
        .join("scenarios")
        .join(name)
        .display()
        .to_string()
}

/// A fresh, empty folder `pvfc-GROUP-TEST-PID` under the system temp dir for one test's
/// files: `group` names the test file, so tests of several files running at once never
/// share one.
pub fn scratch(group: &str, test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pvfc-{group}-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Waits for `child` to end, failing the test after `limit`.
pub fn wait_for(
    child: &mut std::process::Child,
    limit: std::time::Duration,
) -> std::process::ExitStatus {
    let started = std::time::Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        assert!(started.elapsed() < limit, "the program did not stop");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// Sends SIGINT to `child`.
pub fn sigint(child: &std::process::Child) {
    let status = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}

/// Runs `program args`, reads its stderr until a line starts with `prefix`, sends SIGINT,
/// and waits for the end (each within `limit`): the exit status, every line of stderr, and
/// the count K of the last line `pvfc: interrupted by SIGINT: kept the K ...` (a failed
/// assertion without one). For the tests of what a command keeps when a signal stops it
/// part-way (its progress lines say how far it got).
pub fn sigint_at_line(
    program: &str,
    args: &[String],
    prefix: &str,
    limit: std::time::Duration,
) -> (std::process::ExitStatus, Vec<String>, usize) {
    use std::io::BufRead as _;
    let mut child = std::process::Command::new(program)
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{program} does not run: {e}"));
    let child = &mut child;
    let (lines_tx, lines) = std::sync::mpsc::channel();
    let pipe = child.stderr.take().expect("stderr piped");
    let reader = std::thread::spawn(move || {
        for line in std::io::BufReader::new(pipe).lines() {
            let _ = lines_tx.send(line.unwrap());
        }
    });
    let mut seen = Vec::new();
    loop {
        let line = lines
            .recv_timeout(limit)
            .unwrap_or_else(|_| panic!("no line `{prefix}...` in {seen:?}"));
        let found = line.starts_with(prefix);
        seen.push(line);
        if found {
            break;
        }
    }
    sigint(child);
    let status = wait_for(child, limit);
    reader.join().unwrap();
    seen.extend(lines.try_iter());
    let kept = seen
        .last()
        .and_then(|l| l.strip_prefix("pvfc: interrupted by SIGINT: kept the "))
        .and_then(|r| r.split(' ').next())
        .and_then(|k| k.parse().ok())
        .unwrap_or_else(|| panic!("no line saying what was kept: {seen:?}"));
    (status, seen, kept)
}

/// A run's stderr as text, for messages and assertions.
pub fn stderr_text(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// xorshift64* with a Box-Muller normal: reproducible across platforms and runs.
pub struct Rng(u64);

impl Rng {
    /// A generator from a non-zero seed.
    pub fn new(seed: u64) -> Self {
        Rng(seed.max(1))
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let bits = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11;
        bits as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal.
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// An array of normals scaled by `sigma`.
    pub fn normals<const N: usize>(&mut self, sigma: f64) -> [f64; N] {
        std::array::from_fn(|_| sigma * self.normal())
    }

    /// A uniformly random unit quaternion (w, x, y, z), w >= 0.
    pub fn unit_quaternion(&mut self) -> [f64; 4] {
        let mut q: [f64; 4] = self.normals(1.0);
        let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
        let sign = if q[0] < 0.0 { -1.0 } else { 1.0 };
        q.iter_mut().for_each(|c| *c *= sign / n);
        q
    }
}

/// hat(w): the skew matrix with hat(w) v = w x v.
pub fn hat(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// Rotation matrix of a quaternion (w, x, y, z), normalised first.
pub fn rotation_of(q: &[f64; 4]) -> Matrix3<f64> {
    let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
    let (w, x, y, z) = (q[0] / n, q[1] / n, q[2] / n, q[3] / n);
    Matrix3::new(
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    )
}

/// exp(eps^) for eps = [v; w]: (exp(hat(w)), V(w) v), Rodrigues' formulas.
pub fn se3_exp(eps: &[f64; 6]) -> (Matrix3<f64>, Vector3<f64>) {
    let v = Vector3::new(eps[0], eps[1], eps[2]);
    let w = Vector3::new(eps[3], eps[4], eps[5]);
    let theta = w.norm();
    let k = hat(&w);
    let (a, b, c) = if theta < 1e-4 {
        // Taylor series; the first omitted terms are below 1e-17 at this theta.
        let t2 = theta * theta;
        (1.0 - t2 / 6.0, 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        (
            theta.sin() / theta,
            (1.0 - theta.cos()) / (theta * theta),
            (theta - theta.sin()) / (theta * theta * theta),
        )
    };
    let r = Matrix3::identity() + a * k + b * k * k;
    let vmat = Matrix3::identity() + b * k + c * k * k;
    (r, vmat * v)
}

/// Column-major copy of a 3x3 matrix.
pub fn col_major(m: &Matrix3<f64>) -> [f64; 9] {
    std::array::from_fn(|i| m[(i % 3, i / 3)])
}

/// Largest |a_i - b_i| over max(|b|_inf, floor): a norm-wise relative error.
pub fn relative_error(a: &[f64], b: &[f64], floor: f64) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(floor, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
        / scale
}

#[cfg(test)]
mod tests {
    use super::*;
    use pvfc_kernels::Parameters;

    #[test]
    fn parameters_by_name_are_each_shipped_models_own() {
        use pvfc_kernels::visual_servo_integral as integral;
        use pvfc_kernels::{visual_servo as paper, visual_servo_depth as depth};
        let by_name =
            |names: &[&str], domains: &[pvfc_kernels::Domain]| params_by_name(names, domains, 3.0);
        assert_eq!(
            by_name(&paper::PARAMETER_NAMES, &paper::PARAMETER_DOMAINS),
            paper_weights("paper-simulation").to_array()
        );
        assert_eq!(
            by_name(&depth::PARAMETER_NAMES, &depth::PARAMETER_DOMAINS),
            depth_params(3.0).to_array()
        );
        assert_eq!(
            by_name(&integral::PARAMETER_NAMES, &integral::PARAMETER_DOMAINS),
            integral_params(3.0).to_array()
        );
        // A name of no paper weight whose domain refuses `extra` takes 1.
        let positive = [pvfc_kernels::Domain::Positive];
        assert_eq!(params_by_name(&["q_new"], &positive, -2.0), [1.0]);
        assert_eq!(params_by_name(&["q_new"], &positive, 2.0), [2.0]);
    }
}
