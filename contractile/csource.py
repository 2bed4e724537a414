"""C source text every generator writes: CasADi's C for a set of Functions, and the literal tables
and strings of the headers the shared runtimes read (reduced/codegen.py for the rungs, fmu/ode.py and
fmu/interface.py for the FMU)."""

from __future__ import annotations

import os
from pathlib import Path

import casadi as ca


def c_array(ctype: str, name: str, values) -> str:
    """`static const ctype name[n] = {...};` (one zero where `values` is empty: C has no empty array)."""
    values = list(values) or [0]
    body = ", ".join(repr(float(v)) if ctype == "double" else str(int(v)) for v in values)
    return f"static const {ctype} {name}[{len(values)}] = {{{body}}};\n"


def c_string(text: str) -> str:
    """A C string literal of plain ASCII text (no quote or backslash to escape)."""
    if not text.isascii() or '"' in text or "\\" in text:
        raise ValueError(f"not a plain ASCII C string: {text!r}")
    return f'"{text}"'


def c_double(x: float) -> str:
    """A double literal, the infinities by math.h's INFINITY."""
    return "INFINITY" if x == float("inf") else "(-INFINITY)" if x == -float("inf") else repr(float(x))


def generate_c(functions, directory) -> dict:
    """model.c / model.h: CasADi's C for the Functions, into `directory`; returns the work sizes
    the runtime allocates (the largest of each over the Functions: sz_arg, sz_res, sz_iw, sz_w)."""
    gen = ca.CodeGenerator("model.c", {"with_header": True, "with_export": False, "casadi_real": "double",
                                       "casadi_int": "long long int"})
    for f in functions:
        gen.add(f)
    gen.generate(f"{Path(directory)}{os.sep}")
    return {k: max(getattr(f, k)() for f in functions) for k in ("sz_arg", "sz_res", "sz_iw", "sz_w")}
