"""FMU generation from the reduced model (CasADi C code plus a thin FMI layer).

Generated from `contractile.reduced`, never written by hand. Installed as
`contractile.fmu`; docs/fmu.md is its guide.
"""
