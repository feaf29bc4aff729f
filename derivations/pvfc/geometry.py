"""Rigid-body helpers on CasADi expressions, with the conventions of docs/notes/conventions.md."""

import casadi as ca


def hat(w):
    """3x3 skew matrix with hat(w) v = w x v."""
    return ca.vertcat(
        ca.horzcat(0, -w[2], w[1]),
        ca.horzcat(w[2], 0, -w[0]),
        ca.horzcat(-w[1], w[0], 0),
    )


def quat_mul(a, b):
    """Hamilton product a (x) b, scalar first."""
    aw, av = a[0], a[1:4]
    bw, bv = b[0], b[1:4]
    return ca.vertcat(aw * bw - ca.dot(av, bv), aw * bv + bw * av + ca.cross(av, bv))


def quat_phi(q):
    """phi(R(q)) = tr(I - R)/2 = 2 |q_v|^2 / |q|^2, exact for any q != 0."""
    return 2 * ca.sumsqr(q[1:4]) / ca.sumsqr(q)
