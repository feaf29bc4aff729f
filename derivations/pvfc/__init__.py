"""Symbolic derivations of the predictive visual feedback controller (CasADi).

Each module in this package builds one *model*: a set of CasADi functions with named,
documented arguments and a sampler that draws valid random inputs for the reference
fixtures. `export.py` turns every model into one JSON tape file for the Rust generator.
"""
