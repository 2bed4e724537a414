"""Full-field reference: 3D (and axisymmetric solid) finite-strain FE in scikit-fem.

Imports the material law from `contractile`; never restates it. The solver
lands with issue 3; until then `contractile run --model fullfield` says so.
"""
