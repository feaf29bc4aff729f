//! Solver settings and their validation.
//!
//! Everything that sizes a workspace (horizon steps, Krylov dimension) lives here, so a
//! solver is built once from a validated [`Settings`] and never reallocates afterwards.

use core::fmt;

use pvfc_kernels::Num;

use super::start::StartMethod;

/// How the two-point boundary-value problem over the horizon is discretised (in files:
/// `"single"`, `"multiple"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum Shooting {
    /// Ohtsuka's original scheme: the unknowns are the inputs only; states and costates are
    /// recomputed by a forward/backward sweep each time (docs/notes/cgmres.md).
    Single,
    /// States and costates along the horizon are unknowns too, continued along with the
    /// inputs; their defects (the state and costate equations' errors) decay at the same
    /// rate `zeta` as the optimality residual and are eliminated (condensed), so GMRES still
    /// runs over the inputs only. With zero defects the linearisation equals single
    /// shooting's, so on well-conditioned problems both behave alike (as in this crate's
    /// tests); the predicted trajectory being an iterate rather than a function of the
    /// inputs is what Shimizu, Ohtsuka and Diehl (2009) found more robust for unstable
    /// dynamics and long horizons. Costs one extra sweep and a defect pass per update.
    Multiple,
}

/// Where the forward-difference Jacobian products `F_U W` are taken. Both are first-order
/// approximations of the same `F_U(U, x, t)` with the same truncation order in `h`; they
/// differ in how many residual sweeps an update costs. For multiple shooting `F` is the
/// condensed residual `F~` (docs/notes/cgmres.md): at the current point it injects the
/// defects `E` themselves, which reproduces the unknowns, at the shifted one `(1 - h zeta)
/// E`. Exact products ([`Products::Exact`]) are always taken at the current point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum JacobianPoint {
    /// At the measured state and time: `F_U W ~ [F(U + h W, x, t) - F(U, x, t)] / h`.
    /// GMRES then starts from the residual `b - F_U dU0` of the warm start `dU0` formed as
    /// one directional difference, `-zeta F - [F(U + h dU0, x + h xdot, t + h) - F(U, x,
    /// t)] / h` (the telescoped sum of Ohtsuka's two differences), so an update
    /// costs `kmax + 2` sweeps (multiple shooting: `kmax + 2` and its defect pass). The
    /// default.
    Current,
    /// At the shifted point, `F_U W ~ [F(U + h W, x + h xdot, t + h) - F(U, x + h xdot, t +
    /// h)] / h`, exactly as written in Ohtsuka (2004): `kmax + 3` sweeps
    /// (the shifted base is one more; multiple shooting: `kmax + 3` and its defect pass,
    /// its form before the current point was offered for it).
    Shifted,
}

/// How the update forms the Jacobian products `F_U W` of GMRES and the continuation's
/// right-hand side `F_x xdot + F_t` (docs/notes/cgmres.md, "Exact Jacobian products").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Products {
    /// Forward differences of residual sweeps with the step [`Settings::h`]: one sweep per
    /// product. The error of a product is about `h |F_UU| |W|^2 / 2` plus a rounding error
    /// of about `eps |F| / h`, which bounds how small the tracked `|F|` can get. The
    /// default.
    #[default]
    ForwardDifference,
    /// Exact products by tangent sweeps through the model's generated forward-mode
    /// kernels (`f_jvp`, `costate_jvp`, `phix_jvp`): the derivative of the whole
    /// discretised sweep, forward recursion, terminal costate and backward recursion, to
    /// rounding, with no step. The right-hand side is exact too: `F_x xdot` is the tangent
    /// along the measured state's rate and `F_t` the tangent along the horizon's growth
    /// `d(dtau)/dt` (it is in the same sweep). A tangent sweep costs about twice the
    /// floating-point work of a residual sweep (the tangent of each product is two
    /// products). The update then does not use `h` (the initial solve still does).
    Exact,
}

/// Settings of a [`Cgmres`](super::Cgmres) solver. Build with [`Settings::new`] and adjust
/// fields; [`Settings::validate`] (called by the solver's constructor) checks them.
///
/// With the `serde` feature this is also the configuration table of a solver (the
/// simulator's `[rhc]`): every field by its name, except `tf`, spelled `horizon`, and `dt`,
/// which is not part of the table (the control period belongs to the loop; a reader sets it,
/// e.g. from the simulator's `time.dt`). Unknown keys are rejected and every key is
/// required, so a file states each setting it runs with.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Settings {
    /// Number of discretisation steps `N` over the horizon (>= 1).
    pub n: usize,
    /// Final horizon length `T_f` in seconds (> 0).
    #[cfg_attr(feature = "serde", serde(rename = "horizon"))]
    pub tf: f64,
    /// Horizon growth rate `alpha` in 1/s (>= 0): `T(t) = T_f (1 - exp(-alpha (t - t0)))`,
    /// with `t0` the time of the initial solve; `0` means a fixed horizon `T_f`. Growing the
    /// horizon from zero makes the initial problem trivial (zero horizon) and is the usual
    /// remedy for a poor initial guess.
    pub alpha: f64,
    /// Control period `dt` in seconds (> 0): the continuation integrates `U` over it. Not
    /// part of the serialised table (see the type's docs); 0 after deserialising.
    #[cfg_attr(feature = "serde", serde(skip))]
    pub dt: f64,
    /// Stabilisation rate `zeta` of the residual dynamics `dF/dt = -zeta F` (> 0, and below
    /// `2/dt`: an update's Euler step multiplies the residual by `1 - zeta dt`); `1/dt` is
    /// the usual choice.
    pub zeta: f64,
    /// Forward-difference step `h` of the matrix-free Jacobian products (> 0): of every
    /// update's with [`Products::ForwardDifference`], and of the initial solve's (its
    /// Hessian products and central-difference curvature check) in either mode.
    pub h: f64,
    /// Krylov dimension of the continuation's GMRES (>= 1); it is capped at the number of
    /// unknowns `N * NU`, beyond which GMRES has nothing left to add.
    pub kmax: usize,
    /// Relative tolerance of the continuation's GMRES (0 <= `gmres_rtol` < 1): an update
    /// stops adding directions once the residual estimate of its linear system is at most
    /// `gmres_rtol` times the initial one, so `kmax` becomes a bound instead of a count.
    /// `0` (the default) always uses `kmax` directions, as Ohtsuka's C/GMRES does. The
    /// products themselves are only accurate to about `h |F_UU|` relative with forward
    /// differences, so solving the linear system much beyond that buys nothing; with the
    /// paper's settings the relative residual is below `1e-8` after about 4.4 of 10
    /// directions on average (docs/notes/cgmres.md).
    pub gmres_rtol: f64,
    /// Tolerance on `|F|` for the initial solve, by either start method (> 0).
    pub init_tol: f64,
    /// Iteration limit of the initial solve (>= 1): Newton steps, or trust-region trial
    /// steps (accepted or not) of the minimising start.
    pub init_max_iter: usize,
    /// Krylov dimension of the initial solve's inner iterations (>= 1): each (restarted)
    /// GMRES inside a Newton step; for the minimising start, the conjugate gradients of a
    /// trust-region step get the same budget of products as a Newton step's restarts (20
    /// times this). Also the number of Lanczos directions of the curvature check that
    /// follows either start (capped at `N * NU`). Larger than `kmax` because a start must
    /// be accurate, not just a good direction.
    pub init_kmax: usize,
    /// `|F|` above which an update reports divergence instead of continuing (> 0; may be
    /// `f64::INFINITY` to disable the check). For multiple shooting the bound applies to the
    /// whole residual, optimality and defects together.
    pub divergence_bound: f64,
    /// Single or multiple shooting.
    pub shooting: Shooting,
    /// Where the forward-difference Jacobian products are taken (ignored by exact
    /// products, which linearise at the current point).
    pub jacobian_at: JacobianPoint,
    /// Forward-difference or exact Jacobian products in the update.
    pub products: Products,
    /// Whether the Newton-GMRES solves (the [`StartMethod::Newton`](super::StartMethod)
    /// start and [`refine`](super::Cgmres::refine)) shorten a step by backtracking until
    /// `|F|` decreases enough. Without it every Newton step is taken in full, which
    /// converges quadratically near a solution but, from a poor start such as `U = 0` on a
    /// long fixed horizon, overshoots and fails. Not used by the minimising start.
    pub newton_line_search: bool,
    /// How the initial problem is solved: by default minimising the horizon cost
    /// ([`StartMethod::Minimize`], a trust-region Newton-CG that follows negative
    /// curvature), or [`StartMethod::Newton`], damped Newton-GMRES on `|F| = 0`, which may
    /// end at any stationary point. Either start is followed by a curvature check.
    pub start: StartMethod,
    /// Whether a start that the curvature check finds to be a saddle is used anyway
    /// (default `false`: it is an error, [`SolverError::SaddleStart`](super::SolverError),
    /// because the continuation would track the saddle). The report says what was found
    /// either way.
    pub accept_saddle: bool,
}

impl Settings {
    /// Settings for a final horizon `tf` and control period `dt`, with the defaults that the
    /// paper leaves unstated written down here: `N = 10`, `zeta = 1/dt` (the residual is
    /// driven to zero within about one period), `h = 1e-6` (close to the optimum of
    /// forward-difference truncation against rounding for residuals of order one),
    /// `kmax = 10` directions every update (`gmres_rtol = 0`), horizon growth
    /// `alpha = 10 /s` (full horizon after about 0.3 s), single shooting with
    /// forward-difference Jacobian products
    /// ([`Products::ForwardDifference`]) at the current point ([`JacobianPoint::Current`]),
    /// initial solve to `|F| <= 1e-10` in at most 50 steps
    /// with 50-dimensional Krylov spaces (and a 50-direction curvature check), the Newton
    /// solves damped by a line search, and a divergence bound of `1e6` on `|F|`.
    ///
    /// The start minimises the horizon cost ([`StartMethod::Minimize`]) and a start that
    /// the curvature check finds to be a saddle is an error (`accept_saddle = false`).
    pub fn new(tf: f64, dt: f64) -> Self {
        Self {
            n: 10,
            tf,
            alpha: 10.0,
            dt,
            zeta: 1.0 / dt,
            h: 1e-6,
            kmax: 10,
            gmres_rtol: 0.0,
            init_tol: 1e-10,
            init_max_iter: 50,
            init_kmax: 50,
            divergence_bound: 1e6,
            shooting: Shooting::Single,
            jacobian_at: JacobianPoint::Current,
            products: Products::ForwardDifference,
            newton_line_search: true,
            start: StartMethod::Minimize,
            accept_saddle: false,
        }
    }

    /// Checks every field, reporting the first bad one by name and value.
    pub fn validate(&self) -> Result<(), SettingsError> {
        at_least_one("n", self.n)?;
        positive_finite("tf", self.tf)?;
        if self.alpha.is_nan() || self.alpha < 0.0 || self.alpha.is_infinite() {
            return Err(SettingsError::new(
                "alpha",
                SettingValue::Real(self.alpha),
                "must be finite and >= 0",
            ));
        }
        positive_finite("dt", self.dt)?;
        positive_finite("zeta", self.zeta)?;
        // Each update holds the rate over the period, `U <- U + dU dt`, so to first order
        // the residual goes `F <- (1 - zeta dt) F`: it decays only while zeta dt < 2. Beyond,
        // every update amplifies |F| (zeta = 1e300 at dt = 2 ms gave inputs of 1e282 on the
        // first update, with no error: the divergence check sees |F| before the step).
        if self.zeta * self.dt >= 2.0 {
            return Err(SettingsError::new(
                "zeta",
                SettingValue::Real(self.zeta),
                "must be below 2/dt: an update's Euler step over the period multiplies the \
                 residual by 1 - zeta dt, which does not decay once zeta dt >= 2",
            ));
        }
        positive_finite("h", self.h)?;
        at_least_one("kmax", self.kmax)?;
        if !(self.gmres_rtol >= 0.0 && self.gmres_rtol < 1.0) {
            return Err(SettingsError::new(
                "gmres_rtol",
                SettingValue::Real(self.gmres_rtol),
                "must be >= 0 and < 1",
            ));
        }
        positive_finite("init_tol", self.init_tol)?;
        at_least_one("init_max_iter", self.init_max_iter)?;
        at_least_one("init_kmax", self.init_kmax)?;
        if self.divergence_bound.is_nan() || self.divergence_bound <= 0.0 {
            return Err(SettingsError::new(
                "divergence_bound",
                SettingValue::Real(self.divergence_bound),
                "must be > 0 (infinity disables the check)",
            ));
        }
        Ok(())
    }
}

/// The most bytes a solver's workspace may take: 1 GiB. [`Cgmres::new`](super::Cgmres::new)
/// refuses settings whose workspace ([`Settings::workspace_bytes`]) would be larger, before
/// allocating anything ([`SolverError::Workspace`](super::SolverError::Workspace)): such a
/// solver's every update would take far longer than any control period, and zero-filling
/// it could exhaust the machine's memory, which ends the process instead of returning an
/// error. With the default Krylov dimensions (10 and 50) the paper's model fits horizons up
/// to about 82,000 steps; its `N = 10` takes about 190 KiB.
pub const MAX_WORKSPACE_BYTES: usize = 1 << 30;

impl Settings {
    /// The bytes a solver with these settings allocates for a model of `nx` states, `nu`
    /// inputs and `nh` stored Hessian nonzeros per stage ([`OcpModel::NH`]), an upper bound
    /// within a hundredth and 8 KiB (checked against a counting allocator by the tests);
    /// `None` if the count overflows a `usize`. Its terms follow the buffers the
    /// constructors allocate: the continuation's GMRES (a basis of `k + 1` vectors of the
    /// `N nu` unknowns padded to 8, the Hessenberg matrix, the rotations), the curvature
    /// check's Lanczos basis and projections, and per horizon step 16 vectors of inputs, 11
    /// of states and the stage's stored Hessian.
    ///
    /// [`OcpModel::NH`]: pvfc_kernels::OcpModel::NH
    pub fn workspace_bytes(&self, nx: usize, nu: usize, nh: usize) -> Option<usize> {
        let n = self.n;
        let dim = n.checked_mul(nu)?;
        let k = self.kmax.max(self.init_kmax).min(dim).max(1);
        let kl = self.init_kmax.min(dim).max(1);
        let stride = dim.checked_next_multiple_of(8)?;
        let gmres = (k + 1)
            .checked_mul(stride.checked_add(k)?)?
            .checked_add(k.checked_mul(4)?)?
            .checked_add(8)?;
        let lanczos = (kl + 1)
            .checked_mul(dim)?
            .checked_add(kl.checked_mul(kl)?.checked_mul(2)?)?
            .checked_add(kl.checked_mul(2)?)?;
        let per_stage = nu
            .checked_mul(16)?
            .checked_add(nx.checked_mul(11)?)?
            .checked_add(nh)?;
        let stages = n.checked_add(1)?.checked_mul(per_stage)?;
        let doubles = gmres.checked_add(lanczos)?.checked_add(stages)?;
        // The solver's own struct and the model's extra states: a few KiB at most.
        doubles.checked_mul(size_of::<f64>())?.checked_add(4096)
    }
}

fn at_least_one(field: &'static str, value: usize) -> Result<(), SettingsError> {
    if value >= 1 {
        Ok(())
    } else {
        Err(SettingsError::new(
            field,
            SettingValue::Count(value),
            "must be at least 1",
        ))
    }
}

fn positive_finite(field: &'static str, value: f64) -> Result<(), SettingsError> {
    if value > 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(SettingsError::new(
            field,
            SettingValue::Real(value),
            "must be finite and > 0",
        ))
    }
}

/// The value of a rejected setting, as the field holds it: a count is shown to the unit
/// (`usize::MAX` is 18446744073709551615, which an `f64` would round to 1.8446744073709552e19).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SettingValue {
    /// A count field's value (`n`, `kmax`, `init_max_iter`, `init_kmax`).
    Count(usize),
    /// A real field's value.
    Real(f64),
}

impl fmt::Display for SettingValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Count(n) => write!(f, "{n}"),
            Self::Real(v) => write!(f, "{}", Num(*v)),
        }
    }
}

/// A rejected setting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SettingsError {
    /// Name of the offending [`Settings`] field.
    pub field: &'static str,
    /// The rejected value.
    pub value: SettingValue,
    /// What the field must satisfy.
    pub requirement: &'static str,
}

impl SettingsError {
    fn new(field: &'static str, value: SettingValue, requirement: &'static str) -> Self {
        Self {
            field,
            value,
            requirement,
        }
    }
}

impl fmt::Display for SettingsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "invalid C/GMRES setting `{}` = {}: {}",
            self.field, self.value, self.requirement
        )
    }
}

impl core::error::Error for SettingsError {}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::string::ToString;

    use super::*;

    /// A count is shown as given, to the unit; a real value as the library prints numbers.
    #[test]
    fn a_rejected_value_is_shown_as_the_field_holds_it() {
        let mut s = Settings::new(0.04, 0.002);
        let e = SettingsError::new("n", SettingValue::Count(usize::MAX / 12 + 1), "too large");
        let shown = (usize::MAX / 12 + 1).to_string();
        assert_eq!(
            e.to_string(),
            std::format!("invalid C/GMRES setting `n` = {shown}: too large")
        );
        // A workspace that overflows a usize is counted as none.
        s.n = usize::MAX / 12 + 1;
        assert_eq!(s.workspace_bytes(14, 12, 74), None);
        s.n = 10;
        s.kmax = 0;
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "invalid C/GMRES setting `kmax` = 0: must be at least 1"
        );
        s.kmax = 10;
        // zeta dt = 1 (the default, deadbeat) and just below 2 are taken, 2 is not.
        s.zeta = 1.999 / s.dt;
        assert_eq!(s.validate(), Ok(()));
        s.zeta = 2.0 / s.dt;
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "invalid C/GMRES setting `zeta` = 1000: must be below 2/dt: an update's Euler step \
             over the period multiplies the residual by 1 - zeta dt, which does not decay once \
             zeta dt >= 2"
        );
        s.zeta = 1.0 / s.dt;
        s.tf = -1e-300;
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "invalid C/GMRES setting `tf` = -1e-300: must be finite and > 0"
        );
    }
}
