"""A study past the paper: how a depth weight in the cost changes the servoing.

The model `visual_servo_depth` is the paper's with one more cost term, q_dz p_ec,z^2, which
weighs the control error along the optical axis on its own. This script runs the paper's
simulation (Section 4, receding horizon T = 0.04 s, the constant target so that the control
error is the distance to the goal) from a start 25 cm deeper, once per value of q_dz, and
plots the depth error p_ec,z and the input's depth velocity u_c,vz over time. It prints,
per value, the depth error integrated over the run and at its end, the largest normalised
image coordinate max |eta| (1 is the edge of the field of view) and the paper's cost (29)
(with the paper's weights, so the values compare).

    python python/examples/depth_weight.py                        # writes depth_weight.png
    python python/examples/depth_weight.py --q-dz 0 10 100 1000 --out study.pdf

The model is chosen in the scenario (`controller.model`), and `weights.q_dz` is one of its
weights: no code of the library names the model.
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")  # files only; no display needed
import matplotlib.pyplot as plt
import numpy as np

import pvfc

# The paper's start moved 25 cm along the optical axis, away from the target plane.
START = [0.2, 0.2, -1.6]


def run(q_dz: float) -> pvfc.SimulationResult:
    sc = pvfc.builtin_scenario("paper-simulation")
    sc.update(
        {
            "controller.model": "visual_servo_depth",
            "weights.q_dz": q_dz,
            "controller.planner": False,
            "initial.g_co.p": START,
            "initial.g_bar.p": START,
        }
    )
    return pvfc.simulate(sc)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--q-dz", type=float, nargs="+", default=[0.0, 10.0, 100.0, 1000.0])
    ap.add_argument("--out", default="depth_weight.png")
    args = ap.parse_args()

    fig, (ax_z, ax_v) = plt.subplots(2, 1, figsize=(6.4, 6.4), sharex=True)
    print(f"{'q_dz':>8} {'int |z| dt [m s]':>17} {'|z| at end [m]':>15} {'max |eta|':>10} {'cost (29)':>10}")
    for q_dz in args.q_dz:
        r = run(q_dz)
        z = r.x[:, 2]
        integrated = float(np.abs(z).sum() * r.dt)
        s = r.summary
        print(f"{q_dz:8g} {integrated:17.4f} {abs(z[-1]):15.4f} {s['max_abs_eta']:10.3f} {s['cost_final']:10.4f}")
        ax_z.plot(r.t, z, label=f"q_dz = {q_dz:g}")
        ax_v.plot(r.t, r.u[:, 2], label=f"q_dz = {q_dz:g}")
    ax_z.set_ylabel("depth error p_ec,z [m]")
    ax_z.axhline(0.0, color="0.6", lw=0.8)
    ax_z.legend(fontsize=8)
    ax_z.set_title("Depth weight q_dz (model visual_servo_depth), constant target")
    ax_v.set_ylabel("camera input u_c,vz [m/s]")
    ax_v.set_xlabel("t [s]")
    ax_v.axhline(0.0, color="0.6", lw=0.8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=150)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
