#!/usr/bin/env python3
"""Export every model's CasADi functions as JSON tapes for the Rust code generator.

    python derivations/export.py --out generated/export [--c-out DIR]

Run through `cargo xtask regen`, which also runs the generator. Besides one tape per
model it writes `reference/camera_n<n>.json`: CasADi's stacked camera and navigation
functions for several point counts, as fixtures only (no code is generated from them;
the tests check the library's per-point combination against them). The output is
byte-deterministic: fixed sampling seeds, fixed key order, shortest round-trip floats.
"""

import argparse
import math
import os
import random
import sys

# `cargo xtask regen` runs $PVFC_PYTHON, else .venv/bin/python, else python3: name both ways.
INSTALL = (
    "python3 -m venv .venv && .venv/bin/pip install -r derivations/requirements.txt "
    "(cargo xtask regen then uses .venv; or set PVFC_PYTHON to an interpreter that has it)"
)

try:
    import casadi as ca
except ImportError as missing:  # one line, not a traceback: the fix is always the same
    sys.exit(f"error: the derivations need the Python package `{missing.name}` (pinned in derivations/requirements.txt); install it with: {INSTALL}")

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from pvfc.model import DerivationError  # noqa: E402

try:  # a block is checked where the derivation defines it, some at import
    from pvfc import camera, lq, visual_servo, visual_servo_depth, visual_servo_integral  # noqa: E402
except DerivationError as e:
    sys.exit(f"error: {e}")
from pvfc.ocp import sample_tangents  # noqa: E402
from pvfc.tape import SCHEMA, SCHEMA_VERSION, evaluate, instructions, number  # noqa: E402

MODELS = [visual_servo, visual_servo_depth, visual_servo_integral, lq, camera]
FIXTURE_POINTS = 24
SEED = 20130101
REFERENCE_SCHEMA = "pvfc-reference"
REFERENCE_SCHEMA_VERSION = 1


def arg_json(a):
    rows, cols = a.symbol.shape
    return '{"name": "%s", "rows": %d, "cols": %d, "doc": %s}' % (a.name, rows, cols, quote(a.doc))


def quote(text):
    import json

    return json.dumps(text)


def component_json(c):
    default = "null" if c.default is None else number(c.default)
    return '{"name": "%s", "size": %d, "kind": "%s", "doc": %s, "default": %s}' % (
        c.name, c.size, c.kind, quote(c.doc), default)


def components_json(key, components):
    return f'  "{key}": [' + ", ".join(component_json(c) for c in components) + "],"


def instruction_json(rec):
    body = '"op": "%s", "in": [%s], "out": [%s]' % (
        rec["op"],
        ", ".join(str(i) for i in rec["in"]),
        ", ".join(str(i) for i in rec["out"]),
    )
    if "value" in rec:
        body += ', "value": ' + number(rec["value"])
    return "{" + body + "}"


def vector_json(values):
    return "[" + ", ".join(number(v) for v in values) + "]"


def fixture_json(fn, kernel, point, indent, where="", index=0):
    """One fixture: the kernel's inputs at `point` and CasADi's outputs there, on one line.
    A non-finite output is an error: no kernel test can pass on it, and at a sampled point
    inside the model's domain it is a defect of the derivation."""
    outs = evaluate(fn, kernel, point)
    for arg, values in zip(kernel.outputs, outs):
        bad = next((k for k, v in enumerate(values) if not math.isfinite(v)), None)
        if bad is not None:
            raise DerivationError(
                f"{where}kernel {kernel.name}: output {arg.name}[{bad}] is {values[bad]} at fixture point {index} "
                "(a sqrt or log of a negative value, a division by zero or an overflow in the derivation "
                "at a point its sampler draws)"
            )
    ins = [point[a.name] for a in kernel.inputs]
    return indent + '{"inputs": [%s], "outputs": [%s]}' % (
        ", ".join(vector_json(v) for v in ins),
        ", ".join(vector_json(v) for v in outs),
    )


def derivation_of(module):
    """The file that defines `module`, relative to the repository root and with `/`, as the
    export's `derivation` (the same text wherever the export runs from)."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    return os.path.relpath(os.path.abspath(module.__file__), root).replace(os.sep, "/")


def model_json(model, derivation):
    """The export of `model`; `derivation` is the file the generator's errors name."""
    rng = random.Random(f"{SEED}-{model.name}")
    points = [model.sampler(rng) for _ in range(FIXTURE_POINTS)]
    if model.kind == "ocp":
        # The jvp kernels' directions come from a stream of their own, so adding them left
        # every other kernel's fixture points as they were.
        trng = random.Random(f"{SEED}-{model.name}-tangents")
        nx, nu = model.constants["NX"], model.constants["NU"]
        for point in points:
            point.update(sample_tangents(trng, nx, nu))
        # costate_tangent reads the Hessian nonzeros of its point: the fixtures give it
        # those of the same point, so that it must reproduce costate_jvp's fixture.
        hessian = next((k for k in model.kernels if k.name == "hessian"), None)
        if hessian is None:
            raise DerivationError(f"model {model.name}: kind 'ocp' needs a kernel 'hessian' (ocp_kernels makes it)")
        fn = hessian.function()
        for point in points:
            point["hzz"] = evaluate(fn, hessian, point)[0]
    lines = [
        "{",
        f'  "schema": "{SCHEMA}",',
        f'  "schema_version": {SCHEMA_VERSION},',
        f'  "casadi_version": "{ca.__version__}",',
        f'  "model": "{model.name}",',
        f'  "derivation": {quote(derivation)},',
        f'  "kind": "{model.kind}",',
        f'  "doc": {quote(model.doc)},',
        '  "options": {' + ", ".join(f'"{k}": {v}' for k, v in sorted(model.options.items())) + "},",
        '  "constants": {' + ", ".join(f'"{k}": {v}' for k, v in model.constants.items()) + "},",
        components_json("states", model.states),
        components_json("inputs", model.inputs),
        components_json("parameters", model.parameters),
        '  "functions": [',
    ]
    rough = non_smooth_operations(model)
    if rough:
        print(
            f"warning: model {model.name}: its kernels use {', '.join(rough)}, which are not differentiable "
            "everywhere; C/GMRES needs f, l and F twice continuously differentiable (README, Changing the model)",
            file=sys.stderr,
        )
    for index, kernel in enumerate(model.kernels):
        fn = kernel.function()
        tape = instructions(fn)
        fixtures = [
            fixture_json(fn, kernel, point, "        ", f"model {model.name}, ", k) for k, point in enumerate(points)
        ]
        lines += [
            "    {",
            f'      "name": "{kernel.name}",',
            f'      "doc": {quote(kernel.doc)},',
            '      "inputs": [' + ", ".join(arg_json(a) for a in kernel.inputs) + "],",
            '      "outputs": [' + ", ".join(arg_json(a) for a in kernel.outputs) + "],",
            f'      "work_size": {fn.sz_w()},',
            '      "instructions": [',
            ",\n".join("        " + instruction_json(r) for r in tape),
            "      ],",
            '      "fixtures": [',
            ",\n".join(fixtures),
            "      ]",
            "    }" + ("," if index + 1 < len(model.kernels) else ""),
        ]
    lines += ["  ]", "}", ""]
    return "\n".join(lines)


# CasADi operations with a kink, a jump or a branch. Their derivatives exist almost
# everywhere (CasADi differentiates fabs to sign and sign to 0), so every kernel test
# passes at random points while the Newton steps of the solver meet the discontinuity.
NON_SMOOTH = (
    "FABS", "SIGN", "FLOOR", "CEIL", "FMIN", "FMAX", "FMOD", "REMAINDER", "COPYSIGN",
    "IF_ELSE_ZERO", "LT", "LE", "EQ", "NE", "AND", "OR", "NOT",
)


def non_smooth_operations(model):
    """The non-smooth operations of an "ocp" model's kernels, in NON_SMOOTH's order."""
    if model.kind != "ocp":
        return []
    used = {r["op"] for kernel in model.kernels for r in instructions(kernel.function())}
    return [op.lower() for op in NON_SMOOTH if op in used]


def reference_json(n):
    """Schema `pvfc-reference` v1 (SCHEMA.md): one function's arguments and its fixtures."""
    kernel, sampler = camera.reference(n)
    fn = kernel.function()
    rng = random.Random(f"{SEED}-camera-reference-{n}")
    fixtures = []
    for k in range(camera.REFERENCE_FIXTURES):
        fixtures.append(fixture_json(fn, kernel, sampler(rng), "    ", f"reference {n} points, ", k))
    lines = [
        "{",
        f'  "schema": "{REFERENCE_SCHEMA}",',
        f'  "schema_version": {REFERENCE_SCHEMA_VERSION},',
        f'  "casadi_version": "{ca.__version__}",',
        f'  "name": "{kernel.name}",',
        f'  "doc": {quote(kernel.doc)},',
        f'  "points": {n},',
        '  "inputs": [' + ", ".join(arg_json(a) for a in kernel.inputs) + "],",
        '  "outputs": [' + ", ".join(arg_json(a) for a in kernel.outputs) + "],",
        '  "fixtures": [',
        ",\n".join(fixtures),
        "  ]",
        "}",
        "",
    ]
    return "\n".join(lines)


def write_atomically(path, text):
    # A temporary file first so a failed export never leaves half a file.
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(text)
    os.replace(tmp, path)


def check_pinned_casadi():
    """The tapes and fixtures are only reproducible with the pinned CasADi."""
    here = os.path.dirname(os.path.abspath(__file__))
    with open(os.path.join(here, "requirements.txt"), encoding="utf-8") as fh:
        pins = dict(line.strip().split("==", 1) for line in fh if "==" in line and not line.startswith("#"))
    if ca.__version__ != pins["casadi"]:
        sys.exit(
            f"error: CasADi {ca.__version__} is installed but derivations/requirements.txt pins {pins['casadi']}; "
            f"install the pinned one with: {INSTALL}"
        )


def write_casadi_c(models, out_dir):
    """CasADi's C code generator on the same functions, named <model>_<kernel>, in one file
    (CasADi's helper symbols would clash across several files linked together)."""
    os.makedirs(out_dir, exist_ok=True)
    cg = ca.CodeGenerator("casadi_kernels.c", {"with_header": False})
    for model in models:
        for kernel in model.kernels:
            cg.add(kernel.function(f"{model.name}_{kernel.name}"))
    cg.generate(out_dir.rstrip("/") + "/")
    print(f"exported {os.path.join(out_dir, 'casadi_kernels.c')}", file=sys.stderr)


def main():
    try:
        export()
    except DerivationError as e:  # one line naming the model and what is wrong
        sys.exit(f"error: {e}")


def export():
    check_pinned_casadi()
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, help="directory for the <model>.json files")
    parser.add_argument("--c-out", help="also write CasADi's own C code for every kernel here (benchmark reference)")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    built = [(module.build({}), derivation_of(module)) for module in MODELS]
    models = [model for model, _ in built]
    if args.c_out:
        write_casadi_c(models, args.c_out)
    for model, derivation in built:
        path = os.path.join(args.out, model.name + ".json")
        write_atomically(path, model_json(model, derivation))
        print(f"exported {path} ({len(model.kernels)} functions)", file=sys.stderr)
    reference_dir = os.path.join(args.out, "reference")
    os.makedirs(reference_dir, exist_ok=True)
    for n in camera.REFERENCE_POINTS:
        path = os.path.join(reference_dir, f"camera_n{n}.json")
        write_atomically(path, reference_json(n))
        print(f"exported {path} (reference fixtures, {n} points)", file=sys.stderr)


if __name__ == "__main__":
    main()
