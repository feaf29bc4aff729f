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

    def __post_init__(self):
        # The name becomes a Rust parameter and a JSON string: refused here, at the
        # derivation's line, rather than by CasADi's traceback or the generator.
        problem = identifier_problem(self.name)
        if problem is None and re.fullmatch(r"t[0-9]+", self.name):
            problem = "names t<N> are the generator's temporaries"
        if problem:
            raise DerivationError(f"{derivation_site()}Arg {self.name!r}: {problem}")
        rows, cols = self.symbol.shape
        if rows * cols == 0:
            raise DerivationError(
                f"{derivation_site()}Arg {self.name!r}: shape {rows}x{cols}, an argument needs at least one element"
            )


@dataclass
class Kernel:
    """One CasADi function to export; `outputs` are expressions of the input symbols."""

    name: str
    doc: str
    inputs: List[Arg]
    outputs: List[Arg]  # Arg.symbol holds the output expression here

    def __post_init__(self):
        problem = identifier_problem(self.name)
        if problem:
            raise DerivationError(f"{derivation_site()}Kernel {self.name!r}: {problem}")
        if not self.outputs:
            raise DerivationError(f"{derivation_site()}Kernel {self.name!r}: no outputs, a kernel needs at least one")
        seen = set()
        for a in list(self.inputs) + list(self.outputs):
            if a.name in seen:
                raise DerivationError(
                    f"{derivation_site()}Kernel {self.name!r}: argument {a.name!r} is named twice "
                    "(its inputs and outputs need a name each)"
                )
            seen.add(a.name)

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
    # `file:line: ` of the derivation's line that made the block, for the model's checks
    # of where the block is used.
    site: str = field(default="", init=False, repr=False, compare=False)

    def __post_init__(self):
        self.site = derivation_site()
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
MODEL_KINDS = ("ocp", "camera")
# Constants the generator emits in every model module itself.
RESERVED_CONSTANTS = ("STATE_NAMES", "INPUT_NAMES", "PARAMETER_NAMES", "PARAMETER_DOMAINS", "PARAMETER_DEFAULTS", "KERNELS")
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

    def __post_init__(self):
        # What the generator would refuse, refused here with the line of this Model(...)
        # (or of the Component at fault) rather than by the generator, which can only name
        # the model.
        site = derivation_site()
        problem = identifier_problem(self.name)
        if problem:
            raise DerivationError(f"{site}Model {self.name!r}: {problem}")
        where = f"{site}model {self.name}: "
        if self.kind not in MODEL_KINDS:
            raise DerivationError(f"{where}kind {self.kind!r}, expected one of {', '.join(MODEL_KINDS)}")
        for key, value in self.constants.items():
            if not (isinstance(key, str) and re.fullmatch(r"[A-Z][A-Z0-9_]*", key)):
                raise DerivationError(f"{where}constant {key!r}: the name is not SCREAMING_SNAKE_CASE (A-Z, 0-9, _; starting with a letter)")
            if key in RESERVED_CONSTANTS:
                raise DerivationError(f"{where}constant {key!r}: the generator emits a constant of that name itself")
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise DerivationError(f"{where}constant {key} = {value!r}, expected an integer >= 0")
        for key, value in self.options.items():
            if isinstance(value, bool) or not isinstance(value, int):
                raise DerivationError(f"{where}option {key!r} = {value!r}, expected an integer")
        if not self.kernels:
            raise DerivationError(f"{where}no kernels")
        names = set()
        for k in self.kernels:
            if k.name in names:
                raise DerivationError(f"{where}kernel {k.name!r} is there twice (each kernel needs its own name)")
            names.add(k.name)
        for vector_name, blocks in (("states", self.states), ("inputs", self.inputs), ("parameters", self.parameters)):
            seen = set()
            for c in blocks:
                block = f"{c.site}Component {c.name!r}"
                if c.name in seen:
                    raise DerivationError(f"{block}: a second block of that name in the {vector_name} of model {self.name}")
                seen.add(c.name)
                if c.kind == "unit_quaternion" and vector_name != "states":
                    raise DerivationError(
                        f"{block}: kind 'unit_quaternion' is for state blocks, and it is one of the {vector_name} of model {self.name}"
                    )
                if c.kind in ("nonnegative", "positive") and vector_name != "parameters":
                    raise DerivationError(
                        f"{block}: kind {c.kind!r} is for parameter blocks, and it is one of the {vector_name} of model {self.name}"
                    )
                if c.default is not None and vector_name != "parameters":
                    raise DerivationError(
                        f"{block}: a default is for parameter blocks, and it is one of the {vector_name} of model {self.name}"
                    )
        if self.kind == "ocp":
            self._check_layout(where)

    def _check_layout(self, where):
        """An ocp model's NX, NU and NP against its blocks, and its blocks against the
        arguments x, u and p of its kernel `f`."""
        f = next((k for k in self.kernels if k.name == "f"), None)
        for constant, vector_name, blocks, arg in (
            ("NX", "states", self.states, 0),
            ("NU", "inputs", self.inputs, 1),
            ("NP", "parameters", self.parameters, 2),
        ):
            total = sum(c.size for c in blocks)
            listed = ", ".join(c.name for c in blocks) or "none"
            scalars = f"{total} scalar" + ("" if total == 1 else "s")
            if constant not in self.constants:
                raise DerivationError(f"{where}kind 'ocp' needs the constant {constant} (its {vector_name} have {scalars})")
            if self.constants[constant] != total:
                raise DerivationError(
                    f"{where}constant {constant} = {self.constants[constant]}, but its {vector_name} ({listed}) have {scalars}"
                )
            if f is not None and len(f.inputs) == 3:
                rows, cols = f.inputs[arg].symbol.shape
                if rows * cols != total:
                    raise DerivationError(
                        f"{where}its {vector_name} ({listed}) have {scalars}, but kernel f's {f.inputs[arg].name} has "
                        f"{rows * cols}: every scalar of x, u and p belongs to one block"
                    )
