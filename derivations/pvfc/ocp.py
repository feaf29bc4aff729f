"""The kernels every optimal control model exports, from f, l and F.

They are exactly what C/GMRES needs (Ohtsuka 2004): the state equation, the costate
equation's right-hand side H_x, the optimality condition H_u, the terminal costate F_x,
a fused `stage` kernel because f, H_x and H_u of one stage share most of their work, and
a fused `costate` kernel (H_x and H_u without f) for the backward sweep, which has the
stage's f already from the forward sweep and would otherwise recompute and discard it.
"""

import casadi as ca

from .model import Arg, Kernel


def ocp_kernels(x, u, p, f, stage_cost, terminal_cost, x_doc, u_doc, p_doc):
    lmd = ca.SX.sym("lmd", x.shape[0])
    hamiltonian = stage_cost + ca.dot(lmd, f)
    hx = ca.gradient(hamiltonian, x)
    hu = ca.gradient(hamiltonian, u)
    phix = ca.gradient(terminal_cost, x)

    ax = Arg("x", x, x_doc)
    au = Arg("u", u, u_doc)
    al = Arg("lmd", lmd, "costate, same layout as x")
    ap = Arg("p", p, p_doc)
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
    ]
