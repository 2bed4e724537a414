"""Full-field reference: 3D (and axisymmetric solid) finite-strain FE in scikit-fem.

Imports the material law from `contractile`; never restates it. Installed as
`contractile.fullfield`; docs/fullfield.md has the design and its measurements.
"""
