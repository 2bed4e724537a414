"""The sheet's element maps in the generated C, two elements a call.

CasADi's C for a map over the mesh's elements calls the element's Function once per element. The
element Jacobian's code is straight-line and larger than the first-level instruction cache, so
that each call fetches its instructions anew from beyond it: the fetch, not the arithmetic, sets
its cost. pair_maps rewrites each such element Function with a two-lane vector
type (the GCC/Clang vector extension that every compiler fmu/build.py uses supports: SSE2 on x86-64,
NEON on aarch64), every statement the same operation on two elements, and the map's loop to call it
on pairs (an odd count's last element in both lanes). The same operations in the same order: the
same results, bit for bit, at half the instructions fetched per element (docs/fmu.md, "Where the
sheet's step goes"). A Function with a statement it does not know stays as CasADi wrote it.
"""

from __future__ import annotations

import re

LANES_TYPE = "typedef double cx_pair __attribute__((vector_size(16))); /* two elements' values */"

_MAP = re.compile(
    r"(/\* map\d+_\w+:.*?\*/\n)static int (casadi_f\d+)\(const casadi_real\*\* arg, casadi_real\*\* res, "
    r"casadi_int\* iw, casadi_real\* w, int mem\) \{\n"
    r"  casadi_int i;\n  casadi_real\* \*res1;\n  const casadi_real\* \*arg1;\n"
    r"  arg1 = arg\+(\d+);\n  for \(i=0; i<\3; \+\+i\) arg1\[i\]=arg\[i\];\n"
    r"  res1 = res\+(\d+);\n  for \(i=0; i<\4; \+\+i\) res1\[i\]=res\[i\];\n"
    r"  for \(i=0; i<(\d+); \+\+i\) \{\n    if \((casadi_f\d+)\(arg1, res1, iw, w, 0\)\) return 1;\n"
    r"((?:    if \((?:arg1|res1)\[\d+\]\) (?:arg1|res1)\[\d+\]\+=\d+;\n)*)"
    r"  \}\n  return 0;\n\}\n")
_ADVANCE = re.compile(r"    if \((arg1|res1)\[(\d+)\]\) \1\[\2\]\+=(\d+);")
_NUMBER = r"-?(?:\d+\.?\d*(?:e[-+]?\d+)?)"
_OPERAND = rf"(?:a\d+|{_NUMBER})"


def _function(source: str, name: str) -> tuple[int, int] | None:
    """The span of Function `name`'s definition (its comment line to its closing brace)."""
    head = re.search(rf"/\* [^\n]*\*/\nstatic int {name}\(const casadi_real\*\* arg, casadi_real\*\* res, "
                     r"casadi_int\* iw, casadi_real\* w, int mem\) \{\n", source)
    if head is None:
        return None
    end = source.find("\n}\n", head.end())
    return head.start(), end + 3


def _paired_statement(line: str) -> str | None:
    """A statement of CasADi's straight-line C on cx_pair values; None for one it does not know."""
    m = re.fullmatch(r"  (casadi_real) (a\d+(?:, a\d+)*);", line)
    if m:
        return f"  cx_pair {m.group(2)};"
    m = re.fullmatch(r"  (a\d+)=arg\[(\d+)\]\? arg\[\2\]\[(\d+)\] : 0;", line)
    if m:
        a, j, k = m.groups()
        return f"  {a}=arg[{j}] ? (cx_pair){{arg[{j}][{k}], arg2[{j}][{k}]}} : (cx_pair){{0., 0.}};"
    m = re.fullmatch(r"  if \(res\[(\d+)\]!=0\) res\[\1\]\[(\d+)\]=(a\d+);", line)
    if m:
        j, k, a = m.groups()
        return f"  if (res[{j}]!=0) res[{j}][{k}]={a}[0], res2[{j}][{k}]={a}[1];"
    m = re.fullmatch(rf"  (a\d+)=({_NUMBER});", line)
    if m:
        return f"  {m.group(1)}=(cx_pair){{{m.group(2)}, {m.group(2)}}};"
    m = re.fullmatch(r"  (a\d+)=casadi_sq\((a\d+)\);", line)
    if m:
        return f"  {m.group(1)}=({m.group(2)}*{m.group(2)});"  # casadi_sq(x) is x*x
    m = re.fullmatch(r"  (a\d+)=(sqrt|exp|log|sin|cos|tanh|fabs)\((a\d+)\);", line)
    if m:
        a, f, b = m.groups()
        return f"  {a}=(cx_pair){{{f}({b}[0]), {f}({b}[1])}};"
    if re.fullmatch(rf"  a\d+=\({_OPERAND}[-+*/]{_OPERAND}\);", line) or re.fullmatch(r"  a\d+=\(-a\d+\);", line):
        return line  # arithmetic: lane by lane as written (a number is taken in both lanes)
    if line == "  return 0;":
        return line
    return None


def _paired(source: str, span: tuple[int, int], name: str) -> str | None:
    """Function `name` (at span) on pairs: (arg, res) the first lane's, (arg2, res2) the second's."""
    body = source[span[0]:span[1]].split("\n")
    statements = []
    for line in body[2:]:
        if line in ("}", ""):
            continue
        paired = _paired_statement(line)
        if paired is None:
            return None
        statements.append(paired)
    return "\n".join([f"static int {name}_pair(const casadi_real** arg, casadi_real** res, const casadi_real** arg2, "
                      "casadi_real** res2) {", *statements, "}", ""])


def _paired_map(match: re.Match, element: str) -> str:
    """The map's loop on pairs of elements, each lane's arguments and results its element's."""
    comment, name, n_arg, n_res, count = match.group(1), match.group(2), match.group(3), match.group(4), match.group(5)
    advances = _ADVANCE.findall(match.group(7))
    second = [f"    {'arg2' if kind == 'arg1' else 'res2'}[{j}] = {kind}[{j}] && !last ? {kind}[{j}] + {step} : {kind}[{j}];"
              for kind, j, step in advances]
    moves = [f"    if ({kind}[{j}]) {kind}[{j}] += {2 * int(step)};" for kind, j, step in advances]
    return "\n".join([
        f"{comment}static int {name}(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, "
        "int mem) {",
        "  casadi_int i;", "  casadi_real* *res1;", "  const casadi_real* *arg1;",
        f"  const casadi_real* arg2[{n_arg}];", f"  casadi_real* res2[{n_res}];",
        f"  arg1 = arg+{n_arg};", f"  for (i=0; i<{n_arg}; ++i) arg1[i]=arg2[i]=arg[i];",
        f"  res1 = res+{n_res};", f"  for (i=0; i<{n_res}; ++i) res1[i]=res2[i]=res[i];",
        f"  for (i=0; i<{count}; i+=2) {{",
        f"    int last = i + 1 == {count}; /* an odd count: its last element in both lanes */",
        *second, f"    if ({element}_pair(arg1, res1, arg2, res2)) return 1;", *moves,
        "  }", "  return 0;", "}", ""])


def pair_maps(source: str) -> str:
    """model.c with every map over elements whose element Function pairs (_paired_statement) calling
    it two elements at a time, the scalar element Function left out when nothing else calls it."""
    out = source
    for match in list(_MAP.finditer(source)):
        element = match.group(6)
        span = _function(out, element)
        if f"static int {element}_pair(" in out:  # paired for another map already
            paired = ""
        else:
            paired = _paired(out, span, element) if span else None
        if paired is None:
            continue
        new_map = _paired_map(match, element)
        start = out.index(match.group(0))
        out = out[:start] + new_map + out[start + len(match.group(0)):]
        span = _function(out, element)
        calls = len(re.findall(rf"\b{element}\(", out)) - 1  # besides its definition
        out = out[:span[0]] + paired + out[span[1]:] if calls == 0 else out[:span[1]] + paired + out[span[1]:]
    if out is not source:
        first = out.index("static int casadi_f")
        out = out[:first] + LANES_TYPE + "\n\n" + out[first:]
    return out
