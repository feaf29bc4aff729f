"""Figure 5 of the paper: image trajectories of the four points with the field of view.

The paper's Section 4 simulation under receding-horizon control (T = 0.04 s), once with the
navigation-function planner (the proposed scheme, solid) and once with the constant target
of ref. [13] (dashed). Dots mark f(0), squares the image at the end, crosses f(g_cd_f).

    python python/examples/figure5.py                  # writes figure5.png
    python python/examples/figure5.py --out fig5.pdf --scenario scenarios/paper-simulation.toml

Without --scenario it runs the copy of scenarios/paper-simulation.toml compiled into the
package, so it works from any folder.
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")  # files only; no display needed
import matplotlib.pyplot as plt
from matplotlib.patches import Rectangle

import pvfc


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--scenario",
        default=None,
        help="scenario file (default: the built-in paper-simulation scenario)",
    )
    ap.add_argument("--out", default="figure5.png")
    args = ap.parse_args()

    # A relative default path would only work from the repository root.
    if args.scenario is None:
        sc = pvfc.builtin_scenario("paper-simulation")
    else:
        sc = pvfc.load_scenario(args.scenario)
    proposed = pvfc.simulate(sc, planner=True)
    constant = pvfc.simulate(sc, planner=False)

    fig, ax = plt.subplots(figsize=(6.4, 8.2))
    fov = proposed.fov
    ax.add_patch(
        Rectangle(
            (fov["x_min"], fov["y_min"]),
            fov["x_max"] - fov["x_min"],
            fov["y_max"] - fov["y_min"],
            fill=False,
            color="0.3",
            lw=1.5,
            label="field of view",
        )
    )
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i in range(proposed.f.shape[1]):
        c = colors[i % len(colors)]
        for run, style in ((proposed, "-"), (constant, "--")):
            fx, fy = run.f[:, i, 0], run.f[:, i, 1]
            ax.plot(fx, fy, style, color=c, lw=1.4, label=f"point {i + 1}" if style == "-" else None)
            ax.plot(fx[0], fy[0], "o", color=c)
            ax.plot(fx[-1], fy[-1], "s", color=c, mfc="none")
        ax.plot(*proposed.f_final[i], "x", color="k", ms=8)
    ax.plot([], [], "k-", label="proposed (planner)")
    ax.plot([], [], "k--", label="constant target, ref. [13]")
    margin = 0.12 * max(fov["x_max"] - fov["x_min"], fov["y_max"] - fov["y_min"])
    ax.set_xlim(fov["x_min"] - margin, fov["x_max"] + margin)
    ax.set_ylim(fov["y_min"] - margin, fov["y_max"] + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("f_x [px]")
    ax.set_ylabel("f_y [px]")
    horizon = proposed.summary["horizon"]
    ax.set_title(f"Fig. 5: image trajectories (simulation, RHC T = {horizon} s)")
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=150)
    s_on, s_off = proposed.summary, constant.summary
    print(
        f"wrote {args.out}: max |eta| {s_on['max_abs_eta']:.3f} with the planner, "
        f"{s_off['max_abs_eta']:.3f} with the constant target "
        f"({s_off['seconds_outside_fov']:.2f} s outside the FOV)"
    )


if __name__ == "__main__":
    main()
