"""FMU generation from the reduced model (CasADi C code plus a thin FMI layer).

Generated from `reduced`, never written by hand; lands with issue 5.
"""
