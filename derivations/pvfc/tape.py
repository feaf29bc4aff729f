"""CasADi function -> the JSON tape of schema `pvfc-tape` version 3 (see SCHEMA.md)."""

import math

import casadi as ca

SCHEMA = "pvfc-tape"
SCHEMA_VERSION = 3

# CasADi's operation codes by number; the tape stores names so that it does not depend
# on CasADi's internal numbering.
OP_NAMES = {getattr(ca, n): n[3:] for n in dir(ca) if n.startswith("OP_")}


def number(v):
    """A float as JSON text that parses back to the same double: repr is the shortest
    round-trip form; JSON has no inf/nan, so those are strings."""
    v = float(v)
    if math.isnan(v):
        return '"nan"'
    if math.isinf(v):
        return '"inf"' if v > 0 else '"-inf"'
    return repr(v)


def instructions(fn):
    """The instruction tape, one record per CasADi instruction, straight from the
    instruction API: `in` and `out` are instruction_input / instruction_output."""
    out = []
    for k in range(fn.n_instructions()):
        op = OP_NAMES[fn.instruction_id(k)]
        rec = {"op": op, "in": list(fn.instruction_input(k)), "out": list(fn.instruction_output(k))}
        if op == "CONST":
            rec["value"] = fn.instruction_constant(k)
        out.append(rec)
    return out


def evaluate(fn, kernel, point):
    args = []
    for a in kernel.inputs:
        rows, cols = a.symbol.shape
        if a.name not in point:
            raise ValueError(f"kernel {kernel.name}: the sampler gave no value for argument {a.name!r}")
        got = len(point[a.name])
        if got != rows * cols:
            # Usually a sampler written for another layout than the model's blocks.
            raise ValueError(
                f"kernel {kernel.name}: argument {a.name!r} has {rows * cols} values "
                f"({rows}x{cols}), the sampler gave {got}"
            )
        args.append(ca.DM(point[a.name]).reshape((rows, cols)))
    res = fn.call(args)
    return [list(ca.densify(r).nonzeros()) for r in res]
