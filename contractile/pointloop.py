"""C loops that evaluate a one-point CasADi Function at many points.

CasADi generates the one-point function as straight-line C. `one_point_source` adds
a loop that calls it once per point; `four_point_source` rewrites its statements on
four points at once (GCC's vector types, glibc's vector pow/exp/log: AVX2), where
every statement is of a kind the rewrite knows. Both export

    int contractile_eval_many(long n, const double** in, const long* in_stride,
                              double** out, const long* out_stride)

(input i of point k at in[i] + k*in_stride[i], stride 0: broadcast; likewise the
outputs), which contractile.kernels compiles, caches and calls.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

import casadi as ca

_LOOP_C = r"""
#include <stdlib.h>
/* Evaluate the generated one-point function at n points. Input i of point k
   starts at in[i] + k*in_stride[i] (stride 0: broadcast), likewise outputs. */
int contractile_eval_many(long n, const double** in, const long* in_stride,
                          double** out, const long* out_stride) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  if (FNAME_work(&sz_arg, &sz_res, &sz_iw, &sz_w)) return 1;
  const casadi_real** arg = malloc(sizeof(casadi_real*) * (sz_arg > N_IN ? sz_arg : N_IN));
  casadi_real** res = malloc(sizeof(casadi_real*) * (sz_res > N_OUT ? sz_res : N_OUT));
  casadi_int* iw = malloc(sizeof(casadi_int) * (sz_iw > 0 ? sz_iw : 1));
  casadi_real* w = malloc(sizeof(casadi_real) * (sz_w > 0 ? sz_w : 1));
  int status = (arg && res && iw && w) ? 0 : 2;
  for (long k = 0; k < n && status == 0; ++k) {
    for (int i = 0; i < N_IN; ++i) arg[i] = in[i] + k * in_stride[i];
    for (int i = 0; i < N_OUT; ++i) res[i] = out[i] + k * out_stride[i];
    if (FNAME(arg, res, iw, w, 0)) status = 3;
  }
  free(arg); free(res); free(iw); free(w);
  return status;
}
"""


_SIMD_C = r"""
#include <immintrin.h>
#ifndef __AVX2__
#error "the four-point loop needs AVX2"
#endif
typedef double v4 __attribute__((vector_size(32)));
__m256d _ZGVdN4vv_pow(__m256d, __m256d); /* glibc's libmvec */
__m256d _ZGVdN4v_exp(__m256d);
__m256d _ZGVdN4v_log(__m256d);
static inline v4 v4_pow(v4 x, v4 y) { return (v4)_ZGVdN4vv_pow((__m256d)x, (__m256d)y); }
static inline v4 v4_exp(v4 x) { return (v4)_ZGVdN4v_exp((__m256d)x); }
static inline v4 v4_log(v4 x) { return (v4)_ZGVdN4v_log((__m256d)x); }
static inline v4 v4_sq(v4 x) { return x * x; }

/* The generated one-point function's statements on four points at once, one per lane. Input i
   of point k starts at in[i] + k*in_stride[i] (stride 0: broadcast), likewise outputs; past the
   last point the lanes repeat it (the same values written again to the same place). */
int contractile_eval_many(long n, const double** in, const long* in_stride,
                          double** out, const long* out_stride) {
  for (long k = 0; k < n; k += 4) {
    const long p[4] = {k, k + 1 < n ? k + 1 : n - 1, k + 2 < n ? k + 2 : n - 1, k + 3 < n ? k + 3 : n - 1};
POINTERS
BODY
  }
  return 0;
}
"""
_LOAD = re.compile(r"^  (a\d+)=arg\[(\d+)\]\? arg\[\2\]\[(\d+)\] : 0;$", re.M)
_STORE = re.compile(r"^  if \(res\[(\d+)\]!=0\) res\[\1\]\[(\d+)\]=(a\d+|[-+0-9.e]+);$", re.M)
_CONSTANT = re.compile(r"^  (a\d+)=([-+0-9.e]+);$", re.M)
_DECLARATION = re.compile(r"^  casadi_real ", re.M)
_VECTOR_FUNCTIONS = {"pow(": "v4_pow(", "exp(": "v4_exp(", "log(": "v4_log(", "casadi_sq(": "v4_sq("}
# what a rewritten statement may be: a declaration, a load, a store, or arithmetic on a-variables
_REWRITTEN = re.compile(r"    v4 a\d+[, a\d]*;|    a\d+=\(v4\)\{[^}]*\};|    (y\d+_\d\[\d+\]=[-+0-9.e\[\]a]+; ?){4}"
                        r"|  a\d+=[-+*/(), a0-9._]*((v4_pow|v4_exp|v4_log|v4_sq)\([-+*/(), a0-9._]*)*;")


def four_point_source(function: ca.Function, source: str) -> str | None:
    """CasADi's statements of the one-point function rewritten on four points at once (GCC's
    vector types, glibc's vector pow/exp/log), or None where the function uses anything else
    (then the one-point loop serves)."""
    start, end = source.find("static int casadi_f0("), source.find("\n  return 0;\n}", source.find("static int casadi_f0("))
    if start < 0 or end < 0:
        return None
    body = source[source.index("\n", start) + 1:end]
    body = _DECLARATION.sub("    v4 ", body)
    body = _LOAD.sub(lambda m: f"    {m[1]}=(v4){{{', '.join(f'x{m[2]}_{lane}[{m[3]}]' for lane in range(4))}}};", body)
    body = _STORE.sub(lambda m: "    " + " ".join(
        f"y{m[1]}_{lane}[{m[2]}]={m[3]}[{lane}];" if m[3].startswith("a") else f"y{m[1]}_{lane}[{m[2]}]={m[3]};"
        for lane in range(4)), body)
    body = _CONSTANT.sub(lambda m: f"    {m[1]}=(v4){{{m[2]}, {m[2]}, {m[2]}, {m[2]}}};", body)
    for scalar, vector in _VECTOR_FUNCTIONS.items():
        body = body.replace(scalar, vector)
    if not all(_REWRITTEN.fullmatch(line) for line in body.splitlines()):
        return None
    pointers = [f"    const double* x{i}_{lane} = in[{i}] + p[{lane}] * in_stride[{i}];"
                for i in range(function.n_in()) for lane in range(4)]
    pointers += [f"    double* y{i}_{lane} = out[{i}] + p[{lane}] * out_stride[{i}];"
                 for i in range(function.n_out()) for lane in range(4)]
    return _SIMD_C.replace("POINTERS", "\n".join(pointers)).replace("BODY", body)


def casadi_source(function: ca.Function) -> str:
    """CasADi's C for the one-point function (no header, double, long long int)."""
    with tempfile.TemporaryDirectory() as tmp:
        name = function.name()
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            function.generate(f"{name}.c", {"with_header": False, "casadi_real": "double", "casadi_int": "long long int"})
        finally:
            os.chdir(cwd)
        return Path(tmp, f"{name}.c").read_text()


def one_point_source(function: ca.Function) -> str:
    """CasADi's C for the one-point function, followed by the many-point loop."""
    loop = (
        _LOOP_C.replace("FNAME", function.name())
        .replace("N_IN", str(function.n_in()))
        .replace("N_OUT", str(function.n_out()))
    )
    return casadi_source(function) + loop
