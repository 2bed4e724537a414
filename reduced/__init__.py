"""Reduced model: the axisymmetric membrane DAE in CasADi and its fidelity ladder.

Imports the material law from `contractile`; never restates it. Installed as
`contractile.reduced`; docs/reduced.md has the design and its measurements.
"""
