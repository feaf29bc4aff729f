"""The small data model shared by every derivation: a function with documented
arguments, and a model that groups functions under a name and a kind."""

import math
import os
import re
import sys
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional

import casadi as ca


@dataclass
class Arg:
    """One dense argument: CasADi symbol plus the documentation the Rust doc comment gets."""

    name: str
    symbol: ca.SX
    doc: str


@dataclass
class Kernel:
    """One CasADi function to export; `outputs` are expressions of the input symbols."""

    name: str
    doc: str
    inputs: List[Arg]
    outputs: List[Arg]  # Arg.symbol holds the output expression here

    def function(self, name=None) -> ca.Function:
        # Outputs are densified so that every output entry is an explicit instruction:
        # the Rust side then writes every element of its fixed-size output array.
        return ca.Function(
            name or self.name,
            [a.symbol for a in self.inputs],
            [ca.densify(a.symbol) for a in self.outputs],
            [a.name for a in self.inputs],
            [a.name for a in self.outputs],
            {"cse": True},
        )


@dataclass
class Component:
    """A named block of a state, input or parameter vector. The generator turns the
    blocks into names (`STATE_NAMES`, ...), a parameter struct with one field per block,
    for `kind="unit_quaternion"` state blocks a check that rejects a zero, huge or
    non-finite quaternion before any kernel sees it, and for parameter blocks the domain
    every solver, binding and scenario file checks the values against."""

    name: str
    size: int
    doc: str
    # "real" for any block (any finite value); "unit_quaternion" (size 4, scalar first)
    # for state blocks that encode a rotation; "nonnegative" (>= 0) or "positive" (> 0)
    # for parameter blocks whose sign the problem needs (a cost's weight, the input
    # weight that makes H_uu positive definite).
    kind: str = "real"
    # Parameters only: the value a scenario file may omit (None: the key is required).
    default: Optional[float] = None

    def __post_init__(self):
        # Checked here, where the traceback points at the derivation's line, rather than
        # only by the generator, whose message names an export file that is not written.
        problem = identifier_problem(self.name)
        if problem:
            raise DerivationError(f"{derivation_site()}Component {self.name!r}: {problem}")
        if not isinstance(self.size, int) or self.size < 1:
            raise DerivationError(f"{derivation_site()}Component {self.name!r}: size {self.size!r}, expected an integer >= 1")
        if self.kind not in COMPONENT_KINDS:
            raise DerivationError(
                f"{derivation_site()}Component {self.name!r}: kind {self.kind!r}, expected one of {', '.join(COMPONENT_KINDS)}"
            )
        if self.kind == "unit_quaternion" and self.size != 4:
            raise DerivationError(f"{derivation_site()}Component {self.name!r}: a unit quaternion has size 4, not {self.size}")
        if self.default is not None and not admits(self.kind, self.default):
            raise DerivationError(f"{derivation_site()}Component {self.name!r}: the default {self.default!r} is outside its kind {self.kind!r}")


class DerivationError(ValueError):
    """A model that cannot be exported; `export.py` prints it as one `error:` line."""


class MissingBlock(DerivationError, KeyError):
    """A block name that is not one of its vector's (a typo in a derivation)."""

    def __str__(self):  # KeyError's own would quote the message
        return str(self.args[0])


def derivation_site():
    """`file:line: ` of the innermost caller outside this file: the derivation's line."""
    frame = sys._getframe(1)
    while frame is not None and frame.f_code.co_filename in (__file__, "<string>"):
        frame = frame.f_back
    if frame is None:
        return ""
    path = frame.f_code.co_filename
    try:
        path = os.path.relpath(path)
    except ValueError:
        pass
    return f"{path}:{frame.f_lineno}: "


# As the generator's (codegen/src/export.rs): the kinds it knows, and the Rust keywords
# that cannot be a field of the generated parameter struct.
COMPONENT_KINDS = ("real", "unit_quaternion", "nonnegative", "positive")
RUST_KEYWORDS = frozenset(
    "as async await break const continue crate dyn else enum extern false fn for gen if impl in "
    "let loop match mod move mut pub ref return self Self static struct super trait true type "
    "unsafe use where while abstract become box do final macro override priv try typeof unsized "
    "virtual yield".split()
)


def admits(kind, value):
    """Whether a parameter of `kind` may take `value` (as the generated `Domain::admits`)."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        return False
    if not math.isfinite(value):
        return False
    return {"nonnegative": value >= 0.0, "positive": value > 0.0}.get(kind, True)


def identifier_problem(name):
    """Why `name` cannot name a block (it becomes a Rust field, a C field and a scenario
    key), or None."""
    if not (isinstance(name, str) and re.fullmatch(r"[a-z][a-z0-9_]*", name)):
        return "the name is not a snake_case identifier (a-z, 0-9, _; starting with a letter)"
    if name in RUST_KEYWORDS:
        return "the name is a Rust keyword"
    return None


class Blocks(dict):
    """The blocks of one vector by name; a name that is not one of them raises a KeyError
    that lists those that are (a typo in a derivation otherwise says only the name)."""

    def __init__(self, vector_name):
        super().__init__()
        self.vector_name = vector_name

    def __missing__(self, key):
        raise MissingBlock(f"{derivation_site()}{self.vector_name} has no block {key!r}; its blocks are {', '.join(self)}")


def vector(name, components):
    """One CasADi vector symbol laid out as `components`, and its blocks by name."""
    total = sum(c.size for c in components)
    sym = ca.SX.sym(name, total)
    blocks, at = Blocks(name), 0
    for c in components:
        if c.name in blocks:
            raise DerivationError(f"{derivation_site()}{name}: block {c.name!r} is named twice (each block of a vector needs its own name)")
        blocks[c.name] = sym[at] if c.size == 1 else sym[at : at + c.size]
        at += c.size
    return sym, blocks


@dataclass
class Model:
    """A named group of kernels. `kind` tells the generator which trait impl to emit:
    "ocp" models implement `OcpModel`, "camera" models export free functions."""

    name: str
    kind: str
    doc: str
    constants: Dict[str, int]
    kernels: List[Kernel]
    # sampler(rng) -> {input name: list of floats (column-major)} with inputs valid for
    # every kernel of the model (e.g. positive depth, features inside the field of view).
    sampler: Callable
    options: Dict[str, int] = field(default_factory=dict)
    # "ocp" models: the layout of x, u and p, block by block, in vector order.
    states: List[Component] = field(default_factory=list)
    inputs: List[Component] = field(default_factory=list)
    parameters: List[Component] = field(default_factory=list)
