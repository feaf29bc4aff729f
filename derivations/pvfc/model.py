"""The small data model shared by every derivation: a function with documented
arguments, and a model that groups functions under a name and a kind."""

from dataclasses import dataclass, field
from typing import Callable, Dict, List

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
