"""The small data model shared by every derivation: a function with documented
arguments, and a model that groups functions under a name and a kind."""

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


def vector(name, components):
    """One CasADi vector symbol laid out as `components`, and its blocks by name."""
    total = sum(c.size for c in components)
    sym = ca.SX.sym(name, total)
    blocks, at = {}, 0
    for c in components:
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
