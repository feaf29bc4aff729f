"""The kernels every optimal control model exports, from f, l and F.

They are exactly what C/GMRES needs (Ohtsuka 2004): the state equation, the costate
equation's right-hand side H_x, the optimality condition H_u, the terminal costate F_x,
a fused `stage` kernel because f, H_x and H_u of one stage share most of their work, and
a fused `costate` kernel (H_x and H_u without f) for the backward sweep, which has the
stage's f already from the forward sweep and would otherwise recompute and discard it.

For the solver's exact Jacobian products (`Products::Exact`) they also include the
forward-mode directional derivatives (tangents) of the sweep's three stage functions,
by CasADi's `jtimes` on the same expressions: `f_jvp` (the tangent of the state
equation, for the linearised forward sweep), `costate_jvp` (of H_x and H_u together, for
the linearised backward sweep) and `phix_jvp` (F_xx times a direction, the linearised
terminal costate). A tangent sweep through them is the exact product F_U W of the
single-shooting residual, with no step to choose.

GMRES takes `kmax` products at one linearisation point, so the second derivatives of H,
which `costate_jvp` recomputes at every call, are also exported once: `hessian` gives the
nonzeros of the lower triangle of H_zz, z = (x, u), and `costate_tangent` is the same
tangent as `costate_jvp` from those stored values (the f_x^T dlmd part, bilinear in the
inputs, is still formed from x and u): on the visual-servo model 182 against 288
operations per product once multiply-adds are fused.
"""

import casadi as ca

from .model import Arg, Kernel


def ocp_kernels(x, u, p, f, stage_cost, terminal_cost, x_doc, u_doc, p_doc):
    lmd = ca.SX.sym("lmd", x.shape[0])
    hamiltonian = stage_cost + ca.dot(lmd, f)
    hx = ca.gradient(hamiltonian, x)
    hu = ca.gradient(hamiltonian, u)
    phix = ca.gradient(terminal_cost, x)

    # Tangent directions and the directional derivatives along them. Forward mode on the
    # expressions themselves (jtimes with tr = False), which CasADi's common-subexpression
    # elimination then shares with nothing else: each jvp kernel is its own tape.
    nx, nu = x.shape[0], u.shape[0]
    dx = ca.SX.sym("dx", nx)
    du = ca.SX.sym("du", nu)
    dlmd = ca.SX.sym("dlmd", nx)
    df = ca.jtimes(f, ca.vertcat(x, u), ca.vertcat(dx, du))
    dhxu = ca.jtimes(ca.vertcat(hx, hu), ca.vertcat(x, u, lmd), ca.vertcat(dx, du, dlmd))
    dphix = ca.jtimes(phix, x, dx)

    # The stored-Hessian form of the costate tangent: the lower triangle of H_zz as values
    # (its sparsity is fixed by the model), the full symmetric matrix rebuilt from them.
    z = ca.vertcat(x, u)
    h_zz = ca.tril(ca.hessian(hamiltonian, z)[0])
    hzz = ca.SX.sym("hzz", h_zz.nnz())
    stored = ca.SX(h_zz.sparsity(), hzz)
    stored = stored + ca.tril(stored, False).T
    dhxu_stored = ca.mtimes(stored, ca.vertcat(dx, du)) + ca.jtimes(ca.vertcat(hx, hu), lmd, dlmd)

    ax = Arg("x", x, x_doc)
    au = Arg("u", u, u_doc)
    al = Arg("lmd", lmd, "costate, same layout as x")
    ap = Arg("p", p, p_doc)
    adx = Arg("dx", dx, "state tangent (direction), same layout as x")
    adu = Arg("du", du, "input tangent (direction), same layout as u")
    adl = Arg("dlmd", dlmd, "costate tangent (direction), same layout as x")
    out_dx = Arg("dx", f, "state derivative f(x, u, p)")
    out_hx = Arg("hx", hx, "dH/dx")
    out_hu = Arg("hu", hu, "dH/du")
    return [
        Kernel("f", "State equation dx/dt = f(x, u, p).", [ax, au, ap], [out_dx]),
        Kernel("l", "Stage cost l(x, u, p).", [ax, au, ap], [Arg("l", stage_cost, "stage cost")]),
        Kernel("terminal", "Terminal cost F(x, p).", [ax, ap], [Arg("terminal", terminal_cost, "terminal cost")]),
        Kernel("phix", "Gradient of the terminal cost, F_x(x, p).", [ax, ap], [Arg("phix", phix, "dF/dx")]),
        Kernel(
            "hamiltonian",
            "Hamiltonian H = l + lmd^T f (exported so that tests can difference it).",
            [ax, au, al, ap],
            [Arg("h", hamiltonian, "Hamiltonian")],
        ),
        Kernel("hx", "Costate right-hand side H_x(x, u, lmd, p).", [ax, au, al, ap], [out_hx]),
        Kernel("hu", "Optimality condition H_u(x, u, lmd, p).", [ax, au, al, ap], [out_hu]),
        Kernel(
            "stage",
            "f, H_x and H_u of one stage in one pass (shared subexpressions computed once).",
            [ax, au, al, ap],
            [out_dx, out_hx, out_hu],
        ),
        Kernel(
            "costate",
            "H_x and H_u of one stage in one pass, for the backward sweep (f is not recomputed).",
            [ax, au, al, ap],
            [out_hx, out_hu],
        ),
        Kernel(
            "f_jvp",
            "Tangent of the state equation at (x, u): df = f_x dx + f_u du (forward mode).",
            [ax, au, ap, adx, adu],
            [Arg("df", df, "directional derivative of f along (dx, du)")],
        ),
        Kernel(
            "costate_jvp",
            "Tangent of H_x and H_u at (x, u, lmd) along (dx, du, dlmd), in one pass: "
            "dhx = H_xx dx + H_xu du + f_x^T dlmd, dhu = H_ux dx + H_uu du + f_u^T dlmd.",
            [ax, au, al, ap, adx, adu, adl],
            [
                Arg("dhx", dhxu[:nx], "directional derivative of H_x"),
                Arg("dhu", dhxu[nx:], "directional derivative of H_u"),
            ],
        ),
        Kernel(
            "hessian",
            "Nonzeros of the lower triangle of the Hessian H_zz of H with respect to z = (x, u), "
            "column by column (the values costate_tangent reads).",
            [ax, au, al, ap],
            [Arg("hzz", ca.vertcat(*h_zz.nonzeros()), "nonzeros of tril(H_zz)")],
        ),
        Kernel(
            "costate_tangent",
            "costate_jvp from the stored Hessian nonzeros hzz of the same point: dhx, dhu = H_zz (dx, du) "
            "+ (f_x^T dlmd, f_u^T dlmd).",
            [ax, au, ap, Arg("hzz", hzz, "nonzeros of tril(H_zz) from hessian"), adx, adu, adl],
            [
                Arg("dhx", dhxu_stored[:nx], "directional derivative of H_x"),
                Arg("dhu", dhxu_stored[nx:], "directional derivative of H_u"),
            ],
        ),
        Kernel(
            "phix_jvp",
            "Tangent of the terminal costate: dphix = F_xx(x, p) dx.",
            [ax, ap, adx],
            [Arg("dphix", dphix, "directional derivative of F_x along dx")],
        ),
    ]


def sample_tangents(rng, nx, nu):
    """Random tangent directions of unit scale for the jvp kernels' fixtures."""
    return {
        "dx": [rng.gauss(0, 1) for _ in range(nx)],
        "du": [rng.gauss(0, 1) for _ in range(nu)],
        "dlmd": [rng.gauss(0, 1) for _ in range(nx)],
    }


def layout_doc(vector_name, components):
    """`vector_name [a (3), b (4), c]`: the layout of a vector, block by block, for doc
    comments, so that a block added to the model is named there without an edit."""
    blocks = ", ".join(c.name if c.size == 1 else f"{c.name} ({c.size})" for c in components)
    return f"{vector_name} [{blocks}]"


def sample_point(rng, states, inputs, np_):
    """A random point for the kernels' fixtures, drawn block by block from the model's
    layout: unit-quaternion state blocks as quaternions of norm 0.7 to 1.3 (the kernels
    are exact for any q != 0), other state blocks at the scale 0.3, inputs and costates
    of unit scale, and parameters in [0.01, 2] (inside every parameter domain). A block
    added to the model is sampled with no edit here."""

    def quat():
        q = [rng.gauss(0, 1) for _ in range(4)]
        norm = sum(c * c for c in q) ** 0.5
        scale = rng.uniform(0.7, 1.3) / norm
        return [c * scale for c in q]

    x = []
    for c in states:
        x += quat() if c.kind == "unit_quaternion" else [rng.gauss(0, 0.3) for _ in range(c.size)]
    nx, nu = len(x), sum(c.size for c in inputs)
    return {
        "x": x,
        "u": [rng.gauss(0, 1) for _ in range(nu)],
        "lmd": [rng.gauss(0, 1) for _ in range(nx)],
        "p": [rng.uniform(0.01, 2.0) for _ in range(np_)],
    }
