//! Monte Carlo field-of-view studies (`pvfc sweep`) and the study of the paper's unstated
//! assumptions (`pvfc assumptions`), both on the scenario file's `[sweep]` table.
//!
//! **Sampling** ([`draw_samples`]). Sample `i` of a sweep with seed `S` has its own random
//! stream, xoshiro256++ seeded with [`sample_seed`]`(S, i)`, so what it draws does not depend
//! on which thread runs it or in what order. From that stream it draws the initial pose
//! `g_co(0)` (position uniform in the box `[sweep.g_co] position_min..position_max`,
//! rotation vector uniform by volume in the ball around `rotation_center` with semi-axes
//! `rotation_radius`, a ball scaled per axis), then, when the optional tables are present, an initial estimate error
//! `g_ee(0) = gbar(0)^-1 g_co(0)` (position and rotation vector uniform in balls of radii
//! `[sweep.g_ee] position_radius`, `rotation_radius`; without the table the estimate is
//! exact and `initial.g_bar` is not used) and a target geometry (each coordinate of each
//! object point moved uniformly by up to `[sweep.points] xy` in x and y and `z` in z), and
//! last the pixel-noise seed of the sample's runs (noise only with `sensor.noise_std > 0`).
//! Balls are sampled by rejection from the cube (arithmetic only, no library functions), so
//! a stream replays bit for bit. A draw for which the problem is undefined (a point outside
//! the field of view or on the wrong side of the image plane at the start, the estimate or
//! the target; a degenerate target) is rejected with the validation module's reason and
//! redrawn from the same stream, up to [`MAX_DRAWS`] times; every rejection is counted by
//! reason and reported.
//!
//! **Schemes.** Every sample runs every reference of `sweep.references` (`"constant"`: the
//! constant target of ref. \[13\]; `"image"`: the paper's planner; `"hybrid"`: the
//! planar-capable planner, `planner.pose_weight` from the file) under every law of
//! `sweep.laws`, with the rest of the file as it is.
//!
//! **Success** ([`Outcome`]): the run completed (no camera, solver, observer or planner
//! failure), every feature stayed inside the field of view at every control period
//! (`max |eta| < 1` on the true image), a planner did not stall, and at the end of the run
//! the pose error against `g_cd_f` is below `sweep.position_tolerance` (m) and
//! `sweep.rotation_tolerance_deg`, every waypoint of a tour taken (a run that never got
//! past a goal is not converged, however near it ended). A run that fails several criteria is listed under the
//! first of: failure, FOV violation, stall, not converged; the report also counts each
//! criterion on its own.
//!
//! Runs go in parallel on rayon's current pool; results are collected in sample order and
//! carry no wall times, so the outputs ([`sweep_files`]) are the same bytes for any thread
//! count. Each run keeps its summary only ([`Recording::summary_only`]).
//!
//! **Stopping** ([`sweep_until_stopped`]). When `stop` answers yes, no run starts and the
//! runs under way end at their next period; the sweep keeps the longest prefix `0..k` of
//! samples all of whose runs finished. Since a sample's draws depend on `(S, i)` only, that
//! is the sweep of `k` samples, whichever runs happened to finish: its outputs are those of
//! `--samples k`, except that `sweep.json` says `"interrupted": true` with
//! `"samples_requested"` and `sweep.md` begins with a line saying so ([`Sweep::interrupted`]).
//! [`sweep`] is the all-or-nothing form.
//!
//! **One sample by itself** ([`draw_sample`], [`sample_file`]). Sample `i` is drawn alone from
//! its stream and written as a scenario file per scheme, which `pvfc simulate` runs as the
//! sweep ran it.

use core::fmt::Write as _;
use std::collections::BTreeMap;

use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::model::Model;
use crate::output::Files;
use crate::scenario::{
    LawKind, MAX_LINE_BYTES, MAX_LIST_ENTRIES, MAX_NAME_BYTES, PoseSpec, Scenario, ScenarioError,
    ScenarioFile, list_too_long,
};
use crate::sensor::NoiseGenerator;
use crate::simulator::{Recording, RunResult, SimError, Summary, run_recorded};
use crate::sweep_figures;
use crate::text;
use crate::validation::{self, ProblemConfig, ValidationError};
use pvfc::camera::CameraModel;
use pvfc::controller::ControllerError;
use pvfc::planner::PlannerMode;
use pvfc::se3::Pose;

/// Draws per sample before the sweep gives up on its ranges.
pub const MAX_DRAWS: usize = 1000;
/// Most samples one sweep runs (`--samples`): bounds its time and the output's size.
pub const MAX_SAMPLES: usize = 1_000_000;

/// The reference a scheme tracks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ReferenceKind {
    /// The constant target `g_cd = g_cd_f` of ref. \[13\].
    Constant,
    /// The paper's image-space navigation function.
    Image,
    /// The hybrid (planar-capable) navigation function.
    Hybrid,
}

impl ReferenceKind {
    /// The name used in files and outputs.
    pub fn name(self) -> &'static str {
        match self {
            ReferenceKind::Constant => "constant",
            ReferenceKind::Image => "image",
            ReferenceKind::Hybrid => "hybrid",
        }
    }

    /// The planner mode of the reference; `None` for the constant target (no planner).
    pub fn planner_mode(self) -> Option<PlannerMode> {
        match self {
            ReferenceKind::Constant => None,
            ReferenceKind::Image => Some(PlannerMode::Image),
            ReferenceKind::Hybrid => Some(PlannerMode::Hybrid),
        }
    }
}

impl From<PlannerMode> for ReferenceKind {
    /// The reference that follows a planner of this mode.
    fn from(mode: PlannerMode) -> Self {
        match mode {
            PlannerMode::Image => ReferenceKind::Image,
            PlannerMode::Hybrid => ReferenceKind::Hybrid,
        }
    }
}

/// `[sweep.g_co]`: where the initial pose is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PoseRange {
    /// Lower corner of the position box (m).
    pub position_min: [f64; 3],
    /// Upper corner of the position box (m).
    pub position_max: [f64; 3],
    /// Centre of the rotation-vector ball (rad).
    pub rotation_center: [f64; 3],
    /// Semi-axes of the rotation-vector ball along x, y, z (rad), each at most pi: a ball
    /// when equal, an ellipsoid otherwise (`[0, 0, r]`: rotations about the optical axis
    /// only).
    pub rotation_radius: [f64; 3],
}

/// `[sweep.g_ee]`: the initial estimate error `gbar(0)^-1 g_co(0)`.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct EstimateRange {
    /// Radius of the position ball (m).
    pub position_radius: f64,
    /// Radius of the rotation-vector ball (rad), at most pi.
    pub rotation_radius: f64,
}

/// `[sweep.points]`: the target geometry, each point moved in the object frame.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PointJitter {
    /// Largest move of a point's x and y (m).
    pub xy: f64,
    /// Largest move of a point's z (m); 0 keeps a coplanar target coplanar.
    pub z: f64,
}

/// `[sweep.assumptions]`: `pvfc assumptions` runs the paper's table (passivity and every
/// `reproduce.horizons`, constant target and planner) once with the file as it is and once
/// per value listed here, one assumption changed at a time.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AssumptionStudy {
    /// Initial estimates `gbar(0)` to try instead of `initial.g_bar`.
    pub g_bar: Vec<PoseSpec>,
    /// Passivity gain diagonals to try instead of `controller.passivity_gain`.
    pub passivity_gains: Vec<[f64; 12]>,
    /// `lx = ly` (px) to try instead of `camera.intrinsics`.
    pub intrinsics: Vec<f64>,
    /// Horizon growth rates `rhc.alpha` (1/s) to try.
    pub alpha: Vec<f64>,
    /// Several assumptions changed at once, each entry one variant (whole table).
    pub combinations: Vec<Combination>,
}

/// One entry of `sweep.assumptions.combinations`: the values it gives replace the file's,
/// the others stay.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Combination {
    /// Initial estimate `gbar(0)`.
    pub g_bar: Option<PoseSpec>,
    /// Passivity gain diagonal.
    pub passivity_gain: Option<[f64; 12]>,
    /// `lx = ly` (px).
    pub intrinsics: Option<f64>,
    /// `rhc.alpha` (1/s).
    pub alpha: Option<f64>,
}

/// `[sweep]`: the ranges a sweep draws from, the schemes it compares and what counts as
/// success (docs/notes/sweeps.md).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SweepConfig {
    /// References compared (each under every law).
    pub references: Vec<ReferenceKind>,
    /// Laws compared.
    pub laws: Vec<LawKind>,
    /// Final position error below which a run has converged (m).
    pub position_tolerance: f64,
    /// Final rotation error below which a run has converged (degrees).
    pub rotation_tolerance_deg: f64,
    /// Initial pose ranges.
    pub g_co: PoseRange,
    /// Initial estimate error ranges; omitted: an exact estimate.
    pub g_ee: Option<EstimateRange>,
    /// Target geometry; omitted: the file's points.
    pub points: Option<PointJitter>,
    /// The assumption study of `pvfc assumptions`; omitted: that command refuses the file.
    pub assumptions: Option<AssumptionStudy>,
}

/// Range checks of a `[sweep]` table; `err(key, value, reason)` builds the error at the key.
pub(crate) fn check(
    s: &SweepConfig,
    err: &dyn Fn(&str, String, String) -> ScenarioError,
) -> Result<(), ScenarioError> {
    let num_err = |key: &str, v: f64, reason: &str| err(key, text::num(v), reason.into());
    let finite = |key: &str, v: f64| {
        if v.is_finite() {
            Ok(())
        } else {
            Err(num_err(key, v, "must be a finite number"))
        }
    };
    let positive = |key: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(num_err(key, v, "must be a finite number > 0"))
        }
    };
    let radius = |key: &str, v: f64, max: f64, unit: &str| {
        if v.is_finite() && (0.0..=max).contains(&v) {
            Ok(())
        } else {
            Err(num_err(
                key,
                v,
                &format!("must be a number from 0 to {} {unit}", text::num(max)),
            ))
        }
    };
    let distinct = |key: &str, names: Vec<&str>| {
        for (i, n) in names.iter().enumerate() {
            if names[..i].contains(n) {
                return Err(err(key, format!("{names:?}"), format!("lists {n} twice")));
            }
        }
        if names.is_empty() {
            return Err(err(key, "[]".into(), "must list at least one".into()));
        }
        Ok(())
    };
    distinct(
        "sweep.references",
        s.references.iter().map(|r| r.name()).collect(),
    )?;
    distinct("sweep.laws", s.laws.iter().map(|l| l.name()).collect())?;
    positive("sweep.position_tolerance", s.position_tolerance)?;
    positive("sweep.rotation_tolerance_deg", s.rotation_tolerance_deg)?;
    let g = &s.g_co;
    for i in 0..3 {
        finite(&format!("sweep.g_co.position_min[{i}]"), g.position_min[i])?;
        finite(&format!("sweep.g_co.position_max[{i}]"), g.position_max[i])?;
        finite(
            &format!("sweep.g_co.rotation_center[{i}]"),
            g.rotation_center[i],
        )?;
        if g.position_min[i] > g.position_max[i] {
            return Err(num_err(
                &format!("sweep.g_co.position_min[{i}]"),
                g.position_min[i],
                &format!(
                    "exceeds sweep.g_co.position_max[{i}] = {}",
                    text::num(g.position_max[i])
                ),
            ));
        }
    }
    let pi = core::f64::consts::PI;
    for (i, &r) in g.rotation_radius.iter().enumerate() {
        radius(&format!("sweep.g_co.rotation_radius[{i}]"), r, pi, "rad")?;
    }
    if let Some(e) = &s.g_ee {
        radius("sweep.g_ee.position_radius", e.position_radius, 1e3, "m")?;
        radius("sweep.g_ee.rotation_radius", e.rotation_radius, pi, "rad")?;
    }
    if let Some(p) = &s.points {
        radius("sweep.points.xy", p.xy, 1e3, "m")?;
        radius("sweep.points.z", p.z, 1e3, "m")?;
    }
    if let Some(a) = &s.assumptions {
        let run = "a variant of pvfc assumptions, the paper's table run again";
        for (key, len, value) in [
            ("g_bar", a.g_bar.len(), None),
            ("passivity_gains", a.passivity_gains.len(), None),
            ("intrinsics", a.intrinsics.len(), Some(&a.intrinsics)),
            ("alpha", a.alpha.len(), Some(&a.alpha)),
            ("combinations", a.combinations.len(), None),
        ] {
            if len > MAX_LIST_ENTRIES {
                return Err(err(
                    &format!("sweep.assumptions.{key}"),
                    value.map_or_else(|| format!("[{len} entries]"), |v| text::nums(v)),
                    list_too_long(len, run),
                ));
            }
        }
        for (i, spec) in a.g_bar.iter().enumerate() {
            for k in 0..3 {
                finite(&format!("sweep.assumptions.g_bar[{i}].p[{k}]"), spec.p[k])?;
                finite(
                    &format!("sweep.assumptions.g_bar[{i}].xi_theta[{k}]"),
                    spec.xi_theta[k],
                )?;
            }
        }
        for (i, k) in a.passivity_gains.iter().enumerate() {
            for (j, &v) in k.iter().enumerate() {
                positive(&format!("sweep.assumptions.passivity_gains[{i}][{j}]"), v)?;
            }
        }
        for (i, &v) in a.intrinsics.iter().enumerate() {
            positive(&format!("sweep.assumptions.intrinsics[{i}]"), v)?;
        }
        for (i, &v) in a.alpha.iter().enumerate() {
            positive(&format!("sweep.assumptions.alpha[{i}]"), v)?;
        }
        for (i, c) in a.combinations.iter().enumerate() {
            let key = |k: &str| format!("sweep.assumptions.combinations[{i}].{k}");
            if let Some(spec) = &c.g_bar {
                for k in 0..3 {
                    finite(&key(&format!("g_bar.p[{k}]")), spec.p[k])?;
                    finite(&key(&format!("g_bar.xi_theta[{k}]")), spec.xi_theta[k])?;
                }
            }
            for (j, &v) in c.passivity_gain.iter().flatten().enumerate() {
                positive(&key(&format!("passivity_gain[{j}]")), v)?;
            }
            if let Some(v) = c.intrinsics {
                positive(&key("intrinsics"), v)?;
            }
            if let Some(v) = c.alpha {
                positive(&key("alpha"), v)?;
            }
        }
    }
    Ok(())
}

/// SplitMix64's output function: a bijection of `u64` that mixes every input bit into
/// every output bit.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The seed of sample `index` of a sweep with seed `seed`: distinct samples of one sweep
/// get distinct seeds (a bijection of the index for each seed).
pub fn sample_seed(seed: u64, index: u64) -> u64 {
    splitmix64(splitmix64(seed) ^ index)
}

/// A point uniform by volume in the unit ball: rejection from the cube, arithmetic only.
fn unit_ball(rng: &mut NoiseGenerator) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            2.0 * rng.uniform() - 1.0,
            2.0 * rng.uniform() - 1.0,
            2.0 * rng.uniform() - 1.0,
        );
        if v.norm_squared() <= 1.0 {
            return v;
        }
    }
}

/// Uniform in `[lo, hi]`.
fn between(rng: &mut NoiseGenerator, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.uniform()
}

/// Why draws were rejected: the validation error's kind, with the pose it concerns.
fn rejection_reason(e: &ValidationError) -> String {
    match e {
        ValidationError::OutsideFov { pose, .. } => format!("{pose}: outside the field of view"),
        ValidationError::Depth { pose, .. } => format!("{pose}: wrong depth sign"),
        ValidationError::CollinearPoints { .. } => "camera.points: degenerate target".into(),
        other => format!("other: {other}"),
    }
}

/// One accepted sample: what was drawn, and the draws it took.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleDraw {
    /// Sample index.
    pub index: usize,
    /// Draws taken (1: the first was accepted).
    pub draws: usize,
    /// `g_co(0)`.
    pub g_co0: Pose,
    /// `g_co(0)` as drawn, position and rotation vector: a scenario file's `initial.g_co`
    /// with these values gives `g_co0` bit for bit ([`PoseSpec::pose`]).
    pub g_co0_spec: PoseSpec,
    /// `gbar(0)`.
    pub g_bar0: Pose,
    /// Object points (m).
    pub points: Vec<[f64; 3]>,
    /// Pixel-noise seed of its runs.
    pub noise_seed: u64,
    /// This sample's rejected draws by reason (`draws - 1` in all).
    pub rejected: BTreeMap<String, usize>,
}

/// The samples of a sweep, and the rejected draws by reason.
#[derive(Clone, Debug, PartialEq)]
pub struct Draws {
    /// Accepted samples, in index order.
    pub samples: Vec<SampleDraw>,
    /// Rejected draws by reason (sorted by reason).
    pub rejected: BTreeMap<String, usize>,
}

impl Draws {
    /// Samples in index order, with their rejections summed by reason.
    fn of(samples: Vec<SampleDraw>) -> Draws {
        let mut rejected = BTreeMap::new();
        for d in &samples {
            for (r, n) in &d.rejected {
                *rejected.entry(r.clone()).or_insert(0) += n;
            }
        }
        Draws { samples, rejected }
    }

    /// The samples `0..k` with their rejections: what [`draw_samples`] gives for `k`.
    pub fn prefix(&self, k: usize) -> Draws {
        Draws::of(self.samples[..k.min(self.samples.len())].to_vec())
    }
}

/// Why a sweep could not run.
#[derive(Clone, Debug, PartialEq)]
pub enum SweepError {
    /// The scenario file has no `[sweep]` table (or no `[sweep.assumptions]`, or no
    /// `[reproduce]` for the assumption study).
    NotConfigured(String),
    /// A sample found no valid draw within [`MAX_DRAWS`].
    NoValidDraw {
        /// Sample index.
        index: usize,
        /// Rejections of that sample, by reason.
        rejected: BTreeMap<String, usize>,
    },
    /// The caller asked the sweep to stop.
    Interrupted,
}

impl core::fmt::Display for SweepError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SweepError::NotConfigured(m) => f.write_str(m),
            SweepError::NoValidDraw { index, rejected } => {
                write!(f, "sample {index}: {}", no_valid_draw(rejected))
            }
            SweepError::Interrupted => f.write_str("interrupted"),
        }
    }
}

impl std::error::Error for SweepError {}

/// Why a sample has no draw, with its rejections by reason (the words of
/// [`SweepError::NoValidDraw`] after the sample's index).
pub fn no_valid_draw(rejected: &BTreeMap<String, usize>) -> String {
    let reasons: Vec<String> = rejected.iter().map(|(r, n)| format!("{r}: {n}")).collect();
    format!(
        "no valid draw in {MAX_DRAWS}: the [sweep] ranges put the problem outside its domain \
         ({})",
        reasons.join("; ")
    )
}

/// The `[sweep]` table of a scenario, or the error saying it is missing.
pub fn config(sc: &Scenario) -> Result<&SweepConfig, SweepError> {
    sc.sweep.as_ref().ok_or_else(|| {
        SweepError::NotConfigured(format!(
            "scenario `{}` has no [sweep] table: add one (docs/notes/sweeps.md, e.g. \
             scenarios/paper-simulation.toml)",
            sc.name
        ))
    })
}

/// The problem of a scenario with another start, estimate and target geometry, for the
/// validation module.
pub(crate) fn problem(
    sc: &Scenario,
    points: &[[f64; 3]],
    g_co0: Pose,
    g_bar0: Pose,
) -> ProblemConfig {
    ProblemConfig {
        points: points.to_vec(),
        intrinsics: sc.camera.intrinsics(),
        fov: *sc.camera.fov(),
        parameters: sc.parameters,
        passivity_gain: sc.passivity_gain,
        planner: Some(sc.planner_config),
        g_co0,
        g_bar0,
        g_cd_f: sc.g_cd_f,
        waypoints: sc.waypoints.clone(),
        dt: sc.dt,
        duration: sc.duration,
    }
}

/// Draws the accepted samples `0..n` of a sweep (see the module documentation).
pub fn draw_samples(sc: &Scenario, seed: u64, n: usize) -> Result<Draws, SweepError> {
    config(sc)?;
    let samples = (0..n)
        .map(|index| draw_sample(sc, seed, index))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Draws::of(samples))
}

/// Draws sample `index` of a sweep with seed `seed` from its own stream, as
/// [`draw_samples`] does (the same value whatever the sample count).
pub fn draw_sample(sc: &Scenario, seed: u64, index: usize) -> Result<SampleDraw, SweepError> {
    let cfg = config(sc)?;
    let base_points = sc.camera.points();
    let mut rng = NoiseGenerator::new(sample_seed(seed, index as u64));
    let mut rejected = BTreeMap::new();
    for draw in 1..=MAX_DRAWS {
        let g = &cfg.g_co;
        let p = Vector3::from_fn(|i, _| between(&mut rng, g.position_min[i], g.position_max[i]));
        let w = Vector3::from(g.rotation_center)
            + Vector3::from(g.rotation_radius).component_mul(&unit_ball(&mut rng));
        let g_co0_spec = PoseSpec {
            p: p.into(),
            xi_theta: w.into(),
        };
        let g_co0 = g_co0_spec.pose();
        let g_bar0 = match &cfg.g_ee {
            None => g_co0,
            Some(e) => {
                let dp = e.position_radius * unit_ball(&mut rng);
                let dw = e.rotation_radius * unit_ball(&mut rng);
                g_co0.compose(&Pose::from_rotation_vector(dp, dw).inverse())
            }
        };
        let points: Vec<[f64; 3]> = match &cfg.points {
            None => base_points.to_vec(),
            Some(j) => base_points
                .iter()
                .map(|q| {
                    let mut q = *q;
                    for (k, c) in q.iter_mut().enumerate() {
                        let r = if k < 2 { j.xy } else { j.z };
                        *c += r * (2.0 * rng.uniform() - 1.0);
                    }
                    q
                })
                .collect(),
        };
        let noise_seed = rng.next_u64();
        match validation::validate(&problem(sc, &points, g_co0, g_bar0)) {
            Ok(_) => {
                return Ok(SampleDraw {
                    index,
                    draws: draw,
                    g_co0,
                    g_co0_spec,
                    g_bar0,
                    points,
                    noise_seed,
                    rejected,
                });
            }
            Err(errors) => {
                let reason = errors
                    .0
                    .first()
                    .map_or_else(|| "other".into(), rejection_reason);
                *rejected.entry(reason).or_insert(0) += 1;
            }
        }
    }
    Err(SweepError::NoValidDraw { index, rejected })
}

/// The scenario of one scheme: `base` with a reference and a law, and the horizon
/// `rhc.tf` replaced when `horizon` is given.
pub fn scheme_scenario(
    base: &Scenario,
    reference: ReferenceKind,
    law: LawKind,
    horizon: Option<f64>,
) -> Scenario {
    let mode = reference.planner_mode();
    let mut s = base.variant(law, mode.is_some(), horizon);
    if let (Some(p), Some(mode)) = (s.planner.as_mut(), mode) {
        p.mode = mode;
    }
    s
}

/// The scenario of one sample (geometry checked when it was drawn).
fn sample_scenario(base: &Scenario, d: &SampleDraw) -> Scenario {
    let mut s = base.clone();
    let [lx, ly] = base.camera.intrinsics();
    // The points passed the validation module, which builds the same camera model.
    if let Ok(c) = CameraModel::new(&d.points, lx, ly, *base.camera.fov()) {
        s.camera = c;
    }
    s.g_co0 = d.g_co0;
    s.g_bar0 = d.g_bar0;
    s.sensor.seed = d.noise_seed;
    s
}

/// The scenario file of one scheme on one sample, for `pvfc sweep --sample`: `file` (the
/// sweep's file with its command-line overrides applied) with the sample's `g_co(0)`,
/// `gbar(0)`, object points and noise seed, the scheme's law and reference, and without
/// `[reproduce]` (the paper's numbers are not this run's). `pvfc simulate` of it runs what
/// the sweep ran for that row of `sweep.csv`, and judges it by the same `[sweep]`
/// tolerances, which the file keeps for that (the verdict is the row's `outcome`).
///
/// The file is re-serialised from the parsed [`ScenarioFile`] ([`crate::scenario::to_toml`])
/// rather than edited in the original text: the noise seed is a full `u64`, which a TOML
/// editor's integers (`i64`) cannot hold; and every value comes from the types, so no key of
/// the original can be left behind with a value the sample replaced. The original's
/// comments are lost; the file's first lines say where it came from.
///
/// `g_co(0)`, the points and the seed are written as drawn, so they read back bit for bit.
/// `gbar(0)` is too when the estimate is exact (no `[sweep.g_ee]`); a drawn estimate error
/// is a rotation matrix that the file can only give as a rotation vector (`log`, then `exp`
/// when read), which agrees to about 1e-15.
pub fn sample_file(file: &ScenarioFile, d: &SampleDraw, scheme: Scheme, seed: u64) -> ScenarioFile {
    let mut f = file.clone();
    let label = format!("{}-{}", scheme.reference.name(), scheme.law.name());
    // Within the longest name a file may have, so that the sample file reads back: the
    // file's own is shortened (at a character) when the two together would not fit.
    let tail = format!("-sample-{}-{label}", d.index);
    let stem = text::prefix(&file.name, MAX_NAME_BYTES.saturating_sub(tail.len()));
    f.name = format!("{stem}{tail}");
    let head = format!(
        "sample {} of the sweep of `{}` with seed {seed}, scheme {}: ",
        d.index,
        file.name,
        scheme.label(),
    );
    // Likewise within the longest description.
    let room = MAX_LINE_BYTES.saturating_sub(head.len());
    f.description = if file.description.len() <= room {
        head + &file.description
    } else {
        let cut = text::prefix(&file.description, room.saturating_sub(3));
        format!("{head}{cut}...")
    };
    f.camera.points = d.points.clone();
    f.sensor.seed = d.noise_seed;
    f.initial.g_co = d.g_co0_spec;
    f.initial.g_bar = if d.g_bar0 == d.g_co0 {
        d.g_co0_spec
    } else {
        PoseSpec {
            p: d.g_bar0.p.into(),
            xi_theta: pvfc::se3::log_so3(&d.g_bar0.r).into(),
        }
    };
    f.controller.law = scheme.law;
    let mode = scheme.reference.planner_mode();
    f.controller.planner = mode.is_some();
    if let Some(mode) = mode {
        f.planner.mode = mode;
    }
    f.reproduce = None;
    f
}

/// The file name of [`sample_file`]'s scenario: `sample-I-REFERENCE-LAW.toml`.
pub fn sample_file_name(index: usize, scheme: Scheme) -> String {
    format!(
        "sample-{index}-{}-{}.toml",
        scheme.reference.name(),
        scheme.law.name()
    )
}

/// The scenario files of one sample ([`draw_sample`]) of a sweep of `file` with seed
/// `seed`, one per scheme of `schemes` ([`sample_file`], named by [`sample_file_name`]);
/// their first lines name the sweep, `pvfc sweep ARGS` with `args` (the file, the seed and
/// any option that changed the file).
pub fn sample_files(
    file: &ScenarioFile,
    d: &SampleDraw,
    schemes: &[Scheme],
    seed: u64,
    args: &str,
) -> Result<Files, String> {
    let mut files = Files::new();
    for &scheme in schemes {
        let f = sample_file(file, d, scheme, seed);
        let body = crate::scenario::to_toml(&f)?;
        let head = format!(
            "# Sample {} of `pvfc sweep {}`, scheme {}:\n\
             # the sweep's file with the sample's initial poses, object points and noise seed\n\
             # and the scheme's law and reference. `pvfc simulate` on this file reruns the\n\
             # sample's row of sweep.csv.\n\n",
            d.index,
            text::one_line(args),
            scheme.label(),
        );
        files.push((
            sample_file_name(d.index, scheme),
            (head + &body).into_bytes(),
        ));
    }
    Ok(files)
}

/// How one run ended, by the first criterion it failed (module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Every criterion met.
    Success,
    /// Completed in view without a stall, but outside the tolerances at the end, or with a
    /// waypoint never taken.
    NotConverged,
    /// The planner stalled (and the run kept every feature in view).
    Stall,
    /// A feature left the field of view (`max |eta| >= 1`).
    FovViolation,
    /// The receding-horizon solver failed (divergence, a start at a saddle, ...).
    SolverFailure,
    /// The planner failed (step size, step budget, Jacobian).
    PlannerFailure,
    /// The observer failed (the image Jacobian lost rank).
    ObserverFailure,
    /// A point reached the image plane (the camera failed).
    CameraFailure,
    /// Any other run failure (a non-finite input, ...).
    OtherFailure,
}

impl Outcome {
    /// Every outcome, in report order.
    pub const ALL: [Outcome; 9] = [
        Outcome::Success,
        Outcome::NotConverged,
        Outcome::Stall,
        Outcome::FovViolation,
        Outcome::SolverFailure,
        Outcome::PlannerFailure,
        Outcome::ObserverFailure,
        Outcome::CameraFailure,
        Outcome::OtherFailure,
    ];

    /// The name used in outputs.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Success => "success",
            Outcome::NotConverged => "not_converged",
            Outcome::Stall => "stall",
            Outcome::FovViolation => "fov_violation",
            Outcome::SolverFailure => "solver_failure",
            Outcome::PlannerFailure => "planner_failure",
            Outcome::ObserverFailure => "observer_failure",
            Outcome::CameraFailure => "camera_failure",
            Outcome::OtherFailure => "other_failure",
        }
    }

    /// Whether the run stopped early.
    pub fn is_failure(self) -> bool {
        self >= Outcome::SolverFailure
    }

    /// The outcome of a run that a failure stopped.
    pub fn of_error(e: &SimError) -> Outcome {
        match e {
            SimError::Camera(_) => Outcome::CameraFailure,
            SimError::Planner(_) => Outcome::PlannerFailure,
            SimError::Controller { source, .. } => match source {
                ControllerError::Solver(_) => Outcome::SolverFailure,
                ControllerError::Planner(_) => Outcome::PlannerFailure,
                ControllerError::Observer(_) => Outcome::ObserverFailure,
                _ => Outcome::OtherFailure,
            },
            SimError::Write(_) | SimError::Interrupted { .. } => Outcome::OtherFailure,
        }
    }
}

/// Success tolerances.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerances {
    /// Final position error (m).
    pub position: f64,
    /// Final rotation error (degrees).
    pub rotation_deg: f64,
}

impl Tolerances {
    /// The tolerances of a `[sweep]` table.
    pub fn of(cfg: &SweepConfig) -> Self {
        Self {
            position: cfg.position_tolerance,
            rotation_deg: cfg.rotation_tolerance_deg,
        }
    }
}

/// Every feature inside the field of view at every period of a run.
fn fov_kept(s: &Summary) -> bool {
    s.max_abs_eta < 1.0 && s.seconds_outside_fov == 0.0
}

/// Every waypoint taken, and the pose error at the end of a run within the tolerances: a
/// tour that never got past a goal has not done its task, however near the goal it stayed.
fn converged(s: &Summary, tol: Tolerances) -> bool {
    s.waypoints_not_taken == 0
        && s.final_position_error < tol.position
        && s.final_rotation_error_deg < tol.rotation_deg
}

impl Outcome {
    /// The outcome of a run that completed, by the first criterion it fails; `None` when
    /// it kept every feature in view without a stall, took every waypoint and there are no
    /// tolerances to judge its convergence by. A waypoint never taken makes it
    /// `not_converged` with or without tolerances: the tour did not get there.
    pub fn of_completed(s: &Summary, tol: Option<Tolerances>) -> Option<Outcome> {
        if !fov_kept(s) {
            Some(Outcome::FovViolation)
        } else if s.planner_stalled {
            Some(Outcome::Stall)
        } else if s.waypoints_not_taken > 0 {
            Some(Outcome::NotConverged)
        } else {
            let tol = tol?;
            Some(if converged(s, tol) {
                Outcome::Success
            } else {
                Outcome::NotConverged
            })
        }
    }
}

/// What one run contributes to a study: the summary's figures (NaN for a failed run) and
/// its outcome.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunRecord {
    /// Outcome.
    pub outcome: Outcome,
    /// Every feature inside the FOV at every period; `None` for a failed run (a run that
    /// stops early returns no summary, so its FOV history is not known: its outcome is the
    /// failure).
    pub fov_kept: Option<bool>,
    /// The planner stalled; `None` for a failed run, likewise.
    pub stalled: Option<bool>,
    /// Within the tolerances at the end.
    pub converged: bool,
    /// Final position error (m).
    pub final_position_error: f64,
    /// Final rotation error (degrees).
    pub final_rotation_error_deg: f64,
    /// `max |eta|`.
    pub max_abs_eta: f64,
    /// Time with a feature outside the FOV (s).
    pub seconds_outside_fov: f64,
    /// Cost (29) against `g_cd(t)`.
    pub cost_planned: f64,
    /// Cost (29) against `g_cd_f`.
    pub cost_final: f64,
    /// Largest `|F|`.
    pub max_residual: f64,
    /// The planner's final status (`"off"` without one, `""` after a failure).
    pub planner_status: String,
    /// When the failure happened (s), for a failed run.
    pub failure_time: Option<f64>,
    /// The failure, one line, for a failed run.
    pub failure: Option<String>,
}

impl RunRecord {
    /// Classifies a finished run.
    pub fn new(result: &Result<RunResult, SimError>, tol: Tolerances) -> Self {
        match result {
            Ok(r) => Self::of_summary(&r.summary, tol),
            Err(e) => {
                let time = match e {
                    SimError::Controller { time, .. } | SimError::Interrupted { time } => {
                        Some(*time)
                    }
                    SimError::Camera(c) => camera_error_time(c),
                    SimError::Planner(_) | SimError::Write(_) => None,
                };
                RunRecord {
                    outcome: Outcome::of_error(e),
                    fov_kept: None,
                    stalled: None,
                    converged: false,
                    final_position_error: f64::NAN,
                    final_rotation_error_deg: f64::NAN,
                    max_abs_eta: f64::NAN,
                    seconds_outside_fov: f64::NAN,
                    cost_planned: f64::NAN,
                    cost_final: f64::NAN,
                    max_residual: f64::NAN,
                    planner_status: String::new(),
                    failure_time: time,
                    failure: Some(text::one_line(&e.to_string())),
                }
            }
        }
    }

    fn of_summary(s: &Summary, tol: Tolerances) -> Self {
        RunRecord {
            outcome: Outcome::of_completed(s, Some(tol)).unwrap_or(Outcome::Success),
            fov_kept: Some(fov_kept(s)),
            stalled: Some(s.planner_stalled),
            converged: converged(s, tol),
            final_position_error: s.final_position_error,
            final_rotation_error_deg: s.final_rotation_error_deg,
            max_abs_eta: s.max_abs_eta,
            seconds_outside_fov: s.seconds_outside_fov,
            cost_planned: s.cost_planned,
            cost_final: s.cost_final,
            max_residual: s.max_residual,
            planner_status: s.planner_status.clone(),
            failure_time: None,
            failure: None,
        }
    }
}

fn camera_error_time(e: &crate::sensor::SensorError) -> Option<f64> {
    match e {
        crate::sensor::SensorError::LatencyBufferFull { time, .. } => Some(*time),
        crate::sensor::SensorError::Camera(c) => match c {
            pvfc::camera::CameraError::Depth { time, .. } => Some(*time),
            _ => None,
        },
        crate::sensor::SensorError::Parameter { .. } => None,
    }
}

/// Runs scenarios in parallel on rayon's current pool, each keeping its summary only;
/// `stop` is asked before every period of every run, `done` called after each run. The
/// records come back in the order of `jobs`; a stop is [`SweepError::Interrupted`].
pub fn run_parallel<J: Sync>(
    jobs: &[J],
    scenario: &(dyn Fn(&J) -> Scenario + Sync),
    tol: Tolerances,
    stop: &(dyn Fn() -> bool + Sync),
    done: &(dyn Fn() + Sync),
) -> Result<Vec<RunRecord>, SweepError> {
    run_until_stopped(jobs, scenario, tol, stop, done)
        .into_iter()
        .map(|r| r.ok_or(SweepError::Interrupted))
        .collect()
}

/// [`run_parallel`] that keeps what finished: once `stop` answers yes no run starts and the
/// runs under way end at their next period; their entries, and those of the runs never
/// started, are `None`. A `Some` is a run that went to its end (or to its own failure), the
/// same record whatever else was stopped.
pub fn run_until_stopped<J: Sync>(
    jobs: &[J],
    scenario: &(dyn Fn(&J) -> Scenario + Sync),
    tol: Tolerances,
    stop: &(dyn Fn() -> bool + Sync),
    done: &(dyn Fn() + Sync),
) -> Vec<Option<RunRecord>> {
    jobs.par_iter()
        .map(|j| {
            if stop() {
                return None;
            }
            let sc = scenario(j);
            let result = run_recorded(&sc, Recording::summary_only(&|| stop()), &mut |_| {});
            if matches!(result, Err(SimError::Interrupted { .. })) {
                return None;
            }
            done();
            Some(RunRecord::new(&result, tol))
        })
        .collect()
}

/// One scheme: a reference under a law.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Scheme {
    /// Reference.
    pub reference: ReferenceKind,
    /// Law.
    pub law: LawKind,
}

impl Scheme {
    /// `reference/law`, e.g. `image/rhc`.
    pub fn label(&self) -> String {
        format!("{}/{}", self.reference.name(), self.law.name())
    }
}

/// The schemes of a `[sweep]` table: every reference under every law, references first.
pub fn schemes(cfg: &SweepConfig) -> Vec<Scheme> {
    cfg.references
        .iter()
        .flat_map(|&reference| cfg.laws.iter().map(move |&law| Scheme { reference, law }))
        .collect()
}

/// A completed sweep.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// Scenario name.
    pub scenario: String,
    /// The model the receding-horizon schemes ran (`controller.model`).
    pub model: Model,
    /// The sweep's seed.
    pub seed: u64,
    /// The `[sweep]` table.
    pub config: SweepConfig,
    /// Schemes, in column order.
    pub schemes: Vec<Scheme>,
    /// The samples whose runs all finished: all those requested unless the sweep was
    /// stopped ([`sweep_until_stopped`]), then the first of them.
    pub draws: Draws,
    /// The samples requested (`--samples`); more than `draws.samples.len()` when stopped.
    pub samples_requested: usize,
    /// `records[sample][scheme]`.
    pub records: Vec<Vec<RunRecord>>,
    /// The target `g_cd_f`, for describing starts.
    pub g_cd_f: Pose,
    /// Simulated time of each run (s).
    pub duration: f64,
    /// Per-scheme results, computed once from the records ([`Sweep::reports`]).
    reports: Vec<SchemeReport>,
}

/// Total runs of a sweep of `n` samples.
pub fn run_count(sc: &Scenario, n: usize) -> Result<usize, SweepError> {
    Ok(n * schemes(config(sc)?).len())
}

/// Runs a sweep of `n` samples with seed `seed` on rayon's current pool; a stop is
/// [`SweepError::Interrupted`], whatever had finished.
pub fn sweep(
    sc: &Scenario,
    seed: u64,
    n: usize,
    stop: &(dyn Fn() -> bool + Sync),
    done: &(dyn Fn() + Sync),
) -> Result<Sweep, SweepError> {
    let sw = sweep_until_stopped(sc, seed, n, stop, done)?;
    if sw.interrupted() {
        return Err(SweepError::Interrupted);
    }
    Ok(sw)
}

/// Runs a sweep of `n` samples with seed `seed` on rayon's current pool and, when `stop`
/// answers yes before the end, keeps the longest prefix `0..k` of samples all of whose
/// runs finished (module documentation): the same sweep as one of `k` samples, flagged
/// [`Sweep::interrupted`]. [`SweepError::Interrupted`] when no sample finished.
pub fn sweep_until_stopped(
    sc: &Scenario,
    seed: u64,
    n: usize,
    stop: &(dyn Fn() -> bool + Sync),
    done: &(dyn Fn() + Sync),
) -> Result<Sweep, SweepError> {
    let cfg = config(sc)?.clone();
    let draws = draw_samples(sc, seed, n)?;
    let schemes = schemes(&cfg);
    let bases: Vec<Scenario> = schemes
        .iter()
        .map(|s| scheme_scenario(sc, s.reference, s.law, None))
        .collect();
    let jobs: Vec<(usize, usize)> = (0..draws.samples.len())
        .flat_map(|i| (0..schemes.len()).map(move |k| (i, k)))
        .collect();
    let tol = Tolerances::of(&cfg);
    let make = |&(i, k): &(usize, usize)| sample_scenario(&bases[k], &draws.samples[i]);
    let flat = run_until_stopped(&jobs, &make, tol, stop, done);
    let records = complete_prefix(&flat, schemes.len());
    if records.is_empty() && n > 0 {
        return Err(SweepError::Interrupted);
    }
    let mut sw = Sweep {
        scenario: sc.name.clone(),
        model: sc.parameters.model(),
        seed,
        config: cfg,
        schemes,
        draws: draws.prefix(records.len()),
        samples_requested: n,
        records,
        g_cd_f: sc.g_cd_f,
        duration: sc.steps() as f64 * sc.dt,
        reports: Vec::new(),
    };
    sw.reports = sw.compute_reports();
    Ok(sw)
}

/// The runs of `flat` (`width` a sample, in sample order) sample by sample, up to the
/// first sample with a run that did not finish: a prefix, whichever runs happened to
/// finish after it.
fn complete_prefix<T: Clone>(flat: &[Option<T>], width: usize) -> Vec<Vec<T>> {
    flat.chunks(width.max(1))
        .map_while(|runs| runs.iter().cloned().collect::<Option<Vec<T>>>())
        .collect()
}

/// Two-sided 95 % quantile of the standard normal distribution.
const Z95: f64 = 1.959_963_984_540_054;

/// The Wilson score interval of `k` successes in `n` runs at 95 % confidence, `None` for no
/// runs. Unlike `p +- z sqrt(p (1 - p) / n)` it stays inside `[0, 1]` and does not collapse
/// to a point at 0 or `n` successes, where a sweep's rates often are (a scheme that never
/// failed in 200 runs is not certain never to fail: `[0, 1.9 %]`).
pub fn wilson_interval(k: usize, n: usize) -> Option<[f64; 2]> {
    if n == 0 {
        return None;
    }
    let (k, n) = (k.min(n) as f64, n as f64);
    let p = k / n;
    let z2 = Z95 * Z95;
    let denominator = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denominator;
    let half = Z95 * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / denominator;
    Some([(centre - half).max(0.0), (centre + half).min(1.0)])
}

/// Order statistics of the finite values of a figure.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Distribution {
    /// Number of finite values (completed runs).
    pub count: usize,
    /// Smallest.
    pub min: f64,
    /// 10th percentile (nearest rank).
    pub p10: f64,
    /// Median (nearest rank).
    pub median: f64,
    /// 90th percentile (nearest rank).
    pub p90: f64,
    /// Largest.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

impl Distribution {
    /// Of the finite values among `v` (all zero-count NaN when there are none).
    pub fn of(v: impl Iterator<Item = f64>) -> Self {
        let mut v: Vec<f64> = v.filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        if n == 0 {
            return Distribution {
                count: 0,
                min: f64::NAN,
                p10: f64::NAN,
                median: f64::NAN,
                p90: f64::NAN,
                max: f64::NAN,
                mean: f64::NAN,
            };
        }
        let q = |p: f64| v[((p * (n - 1) as f64).round() as usize).min(n - 1)];
        Distribution {
            count: n,
            min: v[0],
            p10: q(0.1),
            median: q(0.5),
            p90: q(0.9),
            max: v[n - 1],
            mean: v.iter().sum::<f64>() / n as f64,
        }
    }
}

/// A failed run, described.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FailureNote {
    /// Sample index.
    pub sample: usize,
    /// Outcome.
    pub outcome: Outcome,
    /// When (s), if known.
    pub time: Option<f64>,
    /// The error.
    pub message: String,
}

/// The results of one scheme over all samples.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SchemeReport {
    /// `reference/law`.
    pub scheme: String,
    /// Reference.
    pub reference: ReferenceKind,
    /// Law.
    pub law: LawKind,
    /// Runs (one per sample; none is dropped).
    pub runs: usize,
    /// Successful runs.
    pub successes: usize,
    /// `successes / runs`.
    pub success_rate: f64,
    /// The 95 % (Wilson score) interval of the success rate, `None` without runs: what the
    /// sample count allows one to say about the scheme's rate on the sampled family.
    pub success_interval: Option<[f64; 2]>,
    /// Runs by outcome (each run counted once, by the first criterion it failed).
    pub outcomes: BTreeMap<String, usize>,
    /// Runs in which a feature left the FOV (whatever else happened).
    pub fov_violations: usize,
    /// Runs whose planner stalled.
    pub stalls: usize,
    /// Runs that stopped early (any failure kind).
    pub run_failures: usize,
    /// Runs that completed outside the tolerances.
    pub not_converged: usize,
    /// Final position error (m) of the completed runs.
    pub final_position_error: Distribution,
    /// Final rotation error (degrees) of the completed runs.
    pub final_rotation_error_deg: Distribution,
    /// `max |eta|` of the completed runs.
    pub max_abs_eta: Distribution,
    /// Cost (29) against `g_cd_f` of the completed runs.
    pub cost_final: Distribution,
    /// Cost (29) against `g_cd(t)` of the completed runs.
    pub cost_planned: Distribution,
    /// Every failed run (at most 100 listed; `run_failures` counts them all).
    pub failures: Vec<FailureNote>,
}

/// Failed runs described per scheme in `sweep.json`; `sweep.csv` has every one.
const LISTED_FAILURES: usize = 100;

impl Sweep {
    /// Whether the sweep was stopped before all the samples requested finished: then it
    /// holds the first `draws.samples.len()` of `samples_requested`.
    pub fn interrupted(&self) -> bool {
        self.draws.samples.len() < self.samples_requested
    }

    /// Per-scheme results, in scheme order.
    pub fn reports(&self) -> &[SchemeReport] {
        &self.reports
    }

    /// Per-scheme results of the records.
    fn compute_reports(&self) -> Vec<SchemeReport> {
        self.schemes
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let recs: Vec<(usize, &RunRecord)> = self
                    .records
                    .iter()
                    .enumerate()
                    .map(|(i, r)| (i, &r[k]))
                    .collect();
                let mut outcomes = BTreeMap::new();
                for o in Outcome::ALL {
                    outcomes.insert(o.name().to_string(), 0);
                }
                for (_, r) in &recs {
                    *outcomes.entry(r.outcome.name().to_string()).or_insert(0) += 1;
                }
                let count =
                    |f: &dyn Fn(&RunRecord) -> bool| recs.iter().filter(|(_, r)| f(r)).count();
                let runs = recs.len();
                let successes = count(&|r| r.outcome == Outcome::Success);
                let dist = |f: &dyn Fn(&RunRecord) -> f64| {
                    Distribution::of(recs.iter().map(|(_, r)| f(r)))
                };
                SchemeReport {
                    scheme: s.label(),
                    reference: s.reference,
                    law: s.law,
                    runs,
                    successes,
                    success_rate: if runs == 0 {
                        0.0
                    } else {
                        successes as f64 / runs as f64
                    },
                    success_interval: wilson_interval(successes, runs),
                    outcomes,
                    fov_violations: count(&|r| r.fov_kept == Some(false)),
                    stalls: count(&|r| r.stalled == Some(true)),
                    run_failures: count(&|r| r.outcome.is_failure()),
                    not_converged: count(&|r| !r.outcome.is_failure() && !r.converged),
                    final_position_error: dist(&|r| r.final_position_error),
                    final_rotation_error_deg: dist(&|r| r.final_rotation_error_deg),
                    max_abs_eta: dist(&|r| r.max_abs_eta),
                    cost_final: dist(&|r| r.cost_final),
                    cost_planned: dist(&|r| r.cost_planned),
                    failures: recs
                        .iter()
                        .filter(|(_, r)| r.outcome.is_failure())
                        .take(LISTED_FAILURES)
                        .map(|(i, r)| FailureNote {
                            sample: *i,
                            outcome: r.outcome,
                            time: r.failure_time,
                            message: r.failure.clone().unwrap_or_default(),
                        })
                        .collect(),
                }
            })
            .collect()
    }

    /// The start of a sample relative to the target: `|p|` (m) and angle (degrees) of
    /// `g_cd_f^-1 g_co(0)`.
    pub fn start_offset(&self, d: &SampleDraw) -> (f64, f64) {
        let e = self.g_cd_f.inverse_compose(&d.g_co0);
        (e.p.norm(), e.rotation_angle().to_degrees())
    }

    /// The results table (markdown): one row per scheme.
    pub fn table(&self) -> String {
        let mut t = String::new();
        if self.interrupted() {
            let k = self.draws.samples.len();
            let _ = writeln!(
                t,
                "interrupted: {k} of {} {} finished; rerun with --samples {k} --seed {} \
                 to repeat exactly these\n",
                self.samples_requested,
                text::noun(self.samples_requested, "sample", "samples"),
                self.seed
            );
        }
        let rejected: usize = self.draws.rejected.values().sum();
        let _ = writeln!(
            t,
            "Sweep of `{}`: {}, seed {}, {} s per run; {} rejected and redrawn. \
             Success: completed, max |eta| < 1 at every period, no stall, final error below \
             {} mm and {} deg.\n",
            self.scenario,
            text::count(self.draws.samples.len(), "sample", "samples"),
            self.seed,
            self.duration,
            text::count(rejected, "draw", "draws"),
            text::num(1e3 * self.config.position_tolerance),
            text::num(self.config.rotation_tolerance_deg),
        );
        t.push_str(
            "Each run is counted once, under the first criterion it fails (failure, FOV, stall, \
             convergence); sweep.json also counts each criterion on its own. The interval of a \
             success rate is its 95 % Wilson score interval over the sampled starts.\n\n",
        );
        t.push_str(
            "| scheme | success [95 % interval] | FOV violation | stall | not converged | run failure | final error median / p90 [mm] | final error median / p90 [deg] | cost vs g_cd_f median / p90 |\n",
        );
        t.push_str("|---|---|---|---|---|---|---|---|---|\n");
        let pct = |k: usize, n: usize| {
            if n == 0 {
                "-".to_string()
            } else {
                format!("{:.1} %", 100.0 * k as f64 / n as f64)
            }
        };
        for r in self.reports() {
            let n = |o: Outcome| r.outcomes.get(o.name()).copied().unwrap_or(0);
            let _ = writeln!(
                t,
                "| {} | {} | {} | {} | {} | {} | {} / {} | {} / {} | {} / {} |",
                r.scheme,
                success_cell(r),
                pct(n(Outcome::FovViolation), r.runs),
                pct(n(Outcome::Stall), r.runs),
                pct(n(Outcome::NotConverged), r.runs),
                pct(r.run_failures, r.runs),
                g(1e3 * r.final_position_error.median),
                g(1e3 * r.final_position_error.p90),
                g(r.final_rotation_error_deg.median),
                g(r.final_rotation_error_deg.p90),
                g(r.cost_final.median),
                g(r.cost_final.p90),
            );
        }
        if !self.draws.rejected.is_empty() {
            t.push_str("\nRejected draws: ");
            let parts: Vec<String> = self
                .draws
                .rejected
                .iter()
                .map(|(r, n)| format!("{r}: {n}"))
                .collect();
            t.push_str(&parts.join("; "));
            t.push('\n');
        }
        t
    }

    /// `sweep.csv`: one row per sample and scheme.
    pub fn csv(&self) -> String {
        let mut s = String::from(
            "sample,draws,scheme,reference,law,outcome,success,fov_kept,stalled,converged,\
             p0_x,p0_y,p0_z,w0_x,w0_y,w0_z,start_distance,start_angle_deg,\
             estimate_position_error,estimate_angle_deg,max_out_of_plane,noise_seed,\
             final_position_error,final_rotation_error_deg,max_abs_eta,seconds_outside_fov,\
             cost_planned,cost_final,max_residual,planner_status,failure_time,failure\n",
        );
        for (d, recs) in self.draws.samples.iter().zip(&self.records) {
            let w = pvfc::se3::log_so3(&d.g_co0.r);
            let (dist, angle) = self.start_offset(d);
            let ee = d.g_bar0.inverse_compose(&d.g_co0);
            let start = format!(
                "{},{},{},{},{},{},{},{},{},{},{},{}",
                d.g_co0.p[0],
                d.g_co0.p[1],
                d.g_co0.p[2],
                w[0],
                w[1],
                w[2],
                dist,
                angle,
                ee.p.norm(),
                ee.rotation_angle().to_degrees(),
                out_of_plane(&d.points),
                d.noise_seed
            );
            for (scheme, r) in self.schemes.iter().zip(recs) {
                let _ = writeln!(
                    s,
                    "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                    d.index,
                    d.draws,
                    scheme.label(),
                    scheme.reference.name(),
                    scheme.law.name(),
                    r.outcome.name(),
                    r.outcome == Outcome::Success,
                    known(r.fov_kept),
                    known(r.stalled),
                    r.converged,
                    start,
                    r.final_position_error,
                    r.final_rotation_error_deg,
                    r.max_abs_eta,
                    r.seconds_outside_fov,
                    r.cost_planned,
                    r.cost_final,
                    r.max_residual,
                    r.planner_status,
                    r.failure_time.map_or(String::new(), |t| t.to_string()),
                    text::csv_quoted(r.failure.as_deref().unwrap_or(""), false),
                );
            }
        }
        s
    }

    /// `sweep.json`: the configuration, the draws and every scheme's report.
    pub fn json(&self) -> String {
        #[derive(Serialize)]
        struct Out<'a> {
            scenario: &'a str,
            model: &'a str,
            seed: u64,
            samples: usize,
            samples_requested: usize,
            interrupted: bool,
            duration: f64,
            sweep: &'a SweepConfig,
            draws_total: usize,
            draws_rejected: BTreeMap<String, usize>,
            schemes: &'a [SchemeReport],
        }
        let out = Out {
            scenario: &self.scenario,
            model: self.model.name(),
            seed: self.seed,
            samples: self.draws.samples.len(),
            samples_requested: self.samples_requested,
            interrupted: self.interrupted(),
            duration: self.duration,
            sweep: &self.config,
            draws_total: self.draws.samples.iter().map(|d| d.draws).sum(),
            draws_rejected: self.draws.rejected.clone(),
            schemes: self.reports(),
        };
        serde_json::to_string_pretty(&out).unwrap_or_else(|_| "{}".into()) + "\n"
    }
}

/// Largest distance of a point from the plane of the first three (m); 0 for a coplanar
/// target.
fn out_of_plane(points: &[[f64; 3]]) -> f64 {
    let v: Vec<Vector3<f64>> = points.iter().map(|p| Vector3::from(*p)).collect();
    if v.len() < 4 {
        return 0.0;
    }
    let n = (v[1] - v[0]).cross(&(v[2] - v[0]));
    let len = n.norm();
    if len == 0.0 {
        return f64::NAN;
    }
    v[3..]
        .iter()
        .map(|q| ((q - v[0]).dot(&n) / len).abs())
        .fold(0.0, f64::max)
}

/// A table number: four decimals in the middle range, exponent form outside, `-` for none.
fn g(v: f64) -> String {
    text::table_num(v, 2, Some("-"))
}

/// The success rate with its 95 % interval, `52.1 % [49.0, 55.2]`.
fn success_cell(r: &SchemeReport) -> String {
    match r.success_interval {
        Some([lo, hi]) => format!(
            "{:.1} % [{:.1}, {:.1}]",
            100.0 * r.success_rate,
            100.0 * lo,
            100.0 * hi
        ),
        None => "-".to_string(),
    }
}

/// A flag of `sweep.csv`: `true` or `false`, empty where it is not known (a failed run).
fn known(flag: Option<bool>) -> String {
    flag.map_or(String::new(), |b| b.to_string())
}

/// The output files of a sweep: `sweep.json`, `sweep.csv`, `sweep.md` and the figures. The
/// same bytes for the same scenario, seed and sample count, whatever the thread count.
pub fn sweep_files(s: &Sweep) -> Files {
    let mut files: Files = vec![
        ("sweep.json".into(), s.json().into_bytes()),
        ("sweep.csv".into(), s.csv().into_bytes()),
        ("sweep.md".into(), s.table().into_bytes()),
    ];
    for (name, svg) in sweep_figures::figures(s) {
        files.push((name, svg.into_bytes()));
    }
    files
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_intervals_match_the_closed_forms() {
        // k = 0 and k = n: [0, z^2 / (n + z^2)] and its mirror; k = n / 2: symmetric about
        // 1/2 with half-width z / (2 sqrt(n + z^2)). For n = 10: 0.27753 and 0.26341.
        let close =
            |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() < 1e-5 && (a[1] - b[1]).abs() < 1e-5;
        let i = |k, n| wilson_interval(k, n).unwrap();
        assert!(close(i(0, 10), [0.0, 0.27753]), "{:?}", i(0, 10));
        assert!(close(i(10, 10), [0.72247, 1.0]), "{:?}", i(10, 10));
        assert!(close(i(5, 10), [0.23659, 0.76341]), "{:?}", i(5, 10));
        // The README's 1000-sample rate of 52.1 % (the formula evaluated separately in
        // Python): about +- 3.1 points.
        assert!(
            close(i(521, 1000), [0.49002, 0.55182]),
            "{:?}",
            i(521, 1000)
        );
        assert_eq!(wilson_interval(0, 0), None);
    }

    #[test]
    fn the_kept_samples_are_the_prefix_of_complete_ones() {
        let (y, n) = (Some(1), None);
        // Sample 2 is complete but sample 1 is not: only sample 0 is kept.
        let flat = [y, y, y, y, n, y, y, y, y];
        assert_eq!(complete_prefix(&flat, 3), vec![vec![1, 1, 1]]);
        assert_eq!(complete_prefix(&flat[..3], 3).len(), 1);
        assert_eq!(complete_prefix(&[y, y, y, y, y, y], 3).len(), 2);
        assert!(complete_prefix(&[n, y, y, y, y, y], 3).is_empty());
    }

    #[test]
    fn sample_seeds_are_distinct_and_fixed() {
        let seeds: std::collections::BTreeSet<u64> =
            (0..10_000).map(|i| sample_seed(7, i)).collect();
        assert_eq!(seeds.len(), 10_000);
        assert_eq!(sample_seed(7, 3), sample_seed(7, 3));
        assert_ne!(sample_seed(7, 3), sample_seed(8, 3));
    }

    #[test]
    fn the_unit_ball_is_filled_uniformly() {
        let mut rng = NoiseGenerator::new(1);
        let v: Vec<Vector3<f64>> = (0..20_000).map(|_| unit_ball(&mut rng)).collect();
        assert!(v.iter().all(|p| p.norm() <= 1.0));
        // Uniform by volume: a fraction 1/8 lies within radius 1/2.
        let inner = v.iter().filter(|p| p.norm() < 0.5).count() as f64 / v.len() as f64;
        assert!((inner - 0.125).abs() < 0.01, "{inner}");
        let mean: Vector3<f64> = v.iter().sum::<Vector3<f64>>() / v.len() as f64;
        assert!(mean.norm() < 0.02, "{mean}");
    }

    #[test]
    fn distributions_use_the_finite_values_by_nearest_rank() {
        let d = Distribution::of([3.0, f64::NAN, 1.0, 2.0, 4.0, 5.0].into_iter());
        assert_eq!(
            (d.count, d.min, d.median, d.max, d.mean),
            (5, 1.0, 3.0, 5.0, 3.0)
        );
        assert_eq!((d.p10, d.p90), (1.0, 5.0));
        assert_eq!(Distribution::of(core::iter::empty()).count, 0);
    }

    #[test]
    fn outcomes_are_ordered_failures_last() {
        assert!(!Outcome::FovViolation.is_failure());
        assert!(Outcome::SolverFailure.is_failure() && Outcome::OtherFailure.is_failure());
        assert_eq!(Outcome::ALL.len(), 9);
    }
}
