"""Reduced model: the axisymmetric membrane DAE in CasADi and its fidelity ladder.

Imports the material law from `contractile`; never restates it. The model
lands with issue 4; until then `contractile run --model reduced` says so.
"""
