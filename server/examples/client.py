#!/usr/bin/env python3
"""Drive pvfc-serve from Python with the standard library only (socket and json).

The client is the camera and the robot: it images the scenario's target points itself,
asks the server for the camera velocity of each period (`step`), and moves its simulated
camera by it, g_co <- exp(-V_wc dt) g_co, as README's Rust example does. Against
`pvfc-serve scenarios/paper-simulation.toml` it runs the paper's Section 4 simulation over
the socket:

    python3 server/examples/client.py 127.0.0.1:7878 [--periods N] [--json]

It prints the velocity every 50 periods and the final distance to the goal; with --json,
one line per period, {"k", "t", "features", "v_wc"} (every number as Python writes it,
which reads back to the same float), and a last line {"periods", "position_error"}.
"""

import argparse
import json
import math
import socket
import sys


class Loop:
    """One connection to pvfc-serve: one request line, one reply line."""

    def __init__(self, address):
        host, _, port = address.rpartition(":")
        self.sock = socket.create_connection((host, int(port)), timeout=30)
        self.file = self.sock.makefile("rwb")

    def request(self, name, argument=None):
        """The `ok` of the reply; an error reply raises RuntimeError with its message."""
        self.file.write(json.dumps({name: argument}).encode() + b"\n")
        self.file.flush()
        line = self.file.readline()
        if not line:
            raise ConnectionError("the server closed the connection")
        reply = json.loads(line)
        if "error" in reply:
            e = reply["error"]
            raise RuntimeError(f"{name}: {e['kind']}: {e['message']}")
        return reply["ok"]

    def close(self):
        self.file.close()
        self.sock.close()


def project(pose, points, intrinsics):
    """The image [fx1, fy1, ...] (px) of the target points at the relative pose g_co:
    x = R q + p in the camera frame, f = (lx x / z, ly y / z)."""
    r, p = pose["r"], pose["p"]
    lx, ly = intrinsics
    features = []
    for q in points:
        x, y, z = (sum(r[i][j] * q[j] for j in range(3)) + p[i] for i in range(3))
        features += [lx * x / z, ly * y / z]
    return features


def motion(v, dt):
    """exp(v^ dt) for a body velocity v = [v; w] held for dt, as a pose {"r", "p"}."""
    u = [c * dt for c in v[:3]]
    w = [c * dt for c in v[3:]]
    t = math.sqrt(sum(c * c for c in w))
    if t < 1e-4:  # the series: the closed forms would divide tiny differences
        a, b, c = 1 - t * t / 6, 0.5 - t * t / 24, 1 / 6 - t * t / 120
    else:
        a, b, c = math.sin(t) / t, (1 - math.cos(t)) / t**2, (t - math.sin(t)) / t**3
    k = [[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]
    kk = [[sum(k[i][m] * k[m][j] for m in range(3)) for j in range(3)] for i in range(3)]
    eye = [[float(i == j) for j in range(3)] for i in range(3)]
    r = [[eye[i][j] + a * k[i][j] + b * kk[i][j] for j in range(3)] for i in range(3)]
    jl = [[eye[i][j] + b * k[i][j] + c * kk[i][j] for j in range(3)] for i in range(3)]
    return {"r": r, "p": [sum(jl[i][j] * u[j] for j in range(3)) for i in range(3)]}


def compose(a, b):
    """a b: b first, then a."""
    r = [[sum(a["r"][i][m] * b["r"][m][j] for m in range(3)) for j in range(3)] for i in range(3)]
    p = [sum(a["r"][i][m] * b["p"][m] for m in range(3)) + a["p"][i] for i in range(3)]
    return {"r": r, "p": p}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("address", help="HOST:PORT of pvfc-serve")
    parser.add_argument("--periods", type=int, help="periods to run (default: the scenario's)")
    parser.add_argument("--json", action="store_true", help="one JSON line per period")
    args = parser.parse_args()

    loop = Loop(args.address)
    info = loop.request("info")
    camera, dt = info["camera"], info["dt"]
    periods = info["steps"] if args.periods is None else args.periods
    g_co = info["g_co0"]  # the scenario's true start
    for k in range(periods):
        t = k * dt
        features = project(g_co, camera["points"], camera["intrinsics"])
        v_wc = loop.request("step", {"t": t, "features": features})["v_wc"]
        g_co = compose(motion([-c for c in v_wc], dt), g_co)
        if args.json:
            print(json.dumps({"k": k, "t": t, "features": features, "v_wc": v_wc}))
        elif k % 50 == 0:
            v, w = v_wc[:3], v_wc[3:]
            print(f"t = {t:5.3f} s  v = [{', '.join(f'{c:+.4f}' for c in v)}] m/s  "
                  f"w = [{', '.join(f'{c:+.4f}' for c in w)}] rad/s")
    goal = info["g_cd_f"]
    # |p of g_cd_f^-1 g_co| = |p_co - p_cd| (a rotation keeps lengths).
    error = math.dist(g_co["p"], goal["p"])
    distance = loop.request("goal_distance")
    loop.close()
    if args.json:
        print(json.dumps({"periods": periods, "position_error": error}))
    else:
        print(f"after {periods} periods the camera is {1e3 * error:.2f} mm from the goal "
              f"(the observer's estimate: {1e3 * distance['position']:.2f} mm)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
