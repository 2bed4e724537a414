"""Vectorised evaluation of a one-point CasADi Function over many points.

The full-field solver calls the material law at every quadrature point of
every Newton iteration, so the one-point Function is generated as C by
CasADi, compiled once with the system C compiler (cached by the hash of the
generated source) and driven by a small C loop over the points (contractile/pointloop.py):
on x86_64 with AVX2 four points per pass (faster than the one-point loop: docs/fullfield.md
measures it), else one (`Kernel.lanes`). Without a C
compiler the same Function runs through CasADi's own `map` (slower, same
numbers); `Kernel.backend` says which one is in use.

Arrays are numpy, one row per point: input i has shape (n, size_in(i)) or a
single row (size_in(i),) that is broadcast to every point.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

from contractile.pointloop import casadi_source, four_point_source, one_point_source


def cache_dir() -> Path:
    """Where compiled kernels live: $CONTRACTILE_CACHE or ~/.cache/contractile."""
    root = os.environ.get("CONTRACTILE_CACHE") or Path.home() / ".cache" / "contractile"
    path = Path(root) / "kernels"
    path.mkdir(parents=True, exist_ok=True)
    return path


def c_compiler() -> str | None:
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return name
    return None


def compiled(function: ca.Function) -> ca.Function:
    """The same Function as CasADi-generated C, compiled and loaded with
    casadi.external (same inputs, outputs and numbers); `function` itself if no
    C compiler is found."""
    if c_compiler() is None:
        return function
    return ca.external(function.name(), str(_shared_library(function.name(), casadi_source(function))))


# The point kernels are compiled for the machine that runs them (the cache is local, and keyed by
# its CPU): FMA and the wider registers make the material law faster (docs/fullfield.md has the ratio).
# Where the compiler refuses -march=native the kernel is compiled without it.
NATIVE_FLAGS = ("-O3", "-march=native")


def _compile(function: ca.Function) -> tuple[Path, int]:
    """Compile `function` with its loop; return the cached shared library and the points it
    evaluates at once: four (four_point_source) where the function's statements allow it and the
    compiler targets AVX2 with glibc's vector math, else one."""
    source = casadi_source(function)
    four = four_point_source(function, source) if " avx2" in _cpu_identity() else None
    if four is not None:
        try:
            return shared_library(function.name(), {"kernel.c": four}, NATIVE_FLAGS + ("-Wl,-z,defs",), ("-lmvec",)), 4
        except RuntimeError:
            pass
    files = {"kernel.c": one_point_source(function)}
    try:
        return shared_library(function.name(), files, NATIVE_FLAGS), 1
    except RuntimeError:
        return shared_library(function.name(), files), 1


# The reduced rungs' Functions (compiled): straight-line arithmetic, which -O1 already schedules. -O3
# calls them no faster and compiles them several times slower, minutes for the largest
# (benchmarks/compile_flags.py; docs/architecture.md, "The suite's cost").
GENERATED_FLAGS = ("-O1",)


def _shared_library(name: str, source: str) -> Path:
    return shared_library(name, {"kernel.c": source}, GENERATED_FLAGS)


def _cpu_identity() -> str:
    """The CPU model and its flags (Linux), else the platform's processor name."""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
        return "|".join(sorted({line for line in lines if line.startswith(("model name", "flags"))}))
    except OSError:
        return platform.processor() or platform.machine()


def shared_library(name: str, files: dict[str, str], flags=("-O3",), libraries=()) -> Path:
    """Compile the .c files among `files` (name: text; headers beside them) once into the
    cache, keyed by the hash of all of them, the flags and the libraries (linked after them);
    return the library."""
    return _cached_library(name, sorted(files.items()), lambda: files, flags, libraries)


def keyed_library(name: str, key: str, files, flags=("-O3",)) -> Path:
    """The library cached under `key` and the flags, where `key` decides the sources' text (it stands
    for them: their hash is not taken); files() gives them, called only when the cache lacks it."""
    return _cached_library(name, key, files, flags)


def _cached_library(name: str, identity, files, flags, libraries=()) -> Path:
    machine = _cpu_identity() if "-march=native" in flags else None  # native code runs on its own CPU only
    key = (identity, tuple(flags), machine) + ((tuple(libraries),) if libraries else ())  # old keys kept
    digest = hashlib.sha256(repr(key).encode()).hexdigest()[:16]
    library = cache_dir() / f"{name}_{digest}.so"
    if library.exists():
        return library
    files = files()
    compiler = c_compiler()
    if compiler is None:
        raise RuntimeError("no C compiler found (set CC)")
    with tempfile.TemporaryDirectory(dir=cache_dir()) as tmp:
        for file_name, text in files.items():
            Path(tmp, file_name).write_text(text)
        built = Path(tmp, "library.so")
        sources = [str(Path(tmp, f)) for f in files if f.endswith(".c")]
        cmd = [compiler, *flags, "-fPIC", "-shared", f"-I{tmp}", *sources, "-o", str(built), *libraries, "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"compiling {name} failed:\n{proc.stderr[-2000:]}")
        os.replace(built, library)  # atomic: concurrent builders never see half a file
    return library


class Kernel:
    """Evaluate a one-point CasADi Function over n points at once."""

    def __init__(self, function: ca.Function, backend: str = "auto"):
        for i in range(function.n_in()):
            if not function.sparsity_in(i).is_dense() or function.size2_in(i) != 1:
                raise ValueError(f"input {function.name_in(i)} of {function.name()} must be a dense column")
        for i in range(function.n_out()):
            if not function.sparsity_out(i).is_dense() or function.size2_out(i) != 1:
                raise ValueError(f"output {function.name_out(i)} of {function.name()} must be a dense column")
        self.function = function
        self.sizes_in = [function.size1_in(i) for i in range(function.n_in())]
        self.sizes_out = [function.size1_out(i) for i in range(function.n_out())]
        self._eval_many = None
        self.lanes = 1  # points per pass of the compiled loop (4: the four-point loop)
        if backend not in ("auto", "c", "casadi"):
            raise ValueError(f"backend must be 'auto', 'c' or 'casadi', got {backend!r}")
        if backend in ("auto", "c"):
            try:
                path, self.lanes = _compile(function)
                library = ctypes.CDLL(str(path))
                self._eval_many = library.contractile_eval_many
                self._eval_many.restype = ctypes.c_int
                self._library = library
            except (RuntimeError, OSError):
                if backend == "c":
                    raise
        self.backend = "c" if self._eval_many is not None else "casadi"

    def _inputs(self, args) -> tuple[int, list[np.ndarray]]:
        if len(args) != len(self.sizes_in):
            raise ValueError(f"{self.function.name()} takes {len(self.sizes_in)} inputs, got {len(args)}")
        arrays, n = [], None
        for i, (arg, size) in enumerate(zip(args, self.sizes_in)):
            a = np.ascontiguousarray(np.asarray(arg, dtype=float))
            if a.ndim == 0:
                a = a.reshape(1)
            if a.ndim == 1 and size == 1 and a.shape[0] != 1:
                a = a.reshape(-1, 1)
            if a.ndim == 1:
                if a.shape[0] != size:
                    raise ValueError(f"input {self.function.name_in(i)} needs {size} values per point, got {a.shape}")
            elif a.ndim == 2 and a.shape[1] == size:
                if n is not None and a.shape[0] != n:
                    raise ValueError(f"input {self.function.name_in(i)} has {a.shape[0]} points, others {n}")
                n = a.shape[0]
            else:
                raise ValueError(f"input {self.function.name_in(i)} needs shape (n, {size}), got {a.shape}")
            arrays.append(a)
        return (1 if n is None else n), arrays

    def __call__(self, *args) -> list[np.ndarray]:
        """Outputs as arrays of shape (n, size_out(i))."""
        n, arrays = self._inputs(args)
        outputs = [np.empty((n, size)) for size in self.sizes_out]
        if self._eval_many is not None:
            in_ptr = (ctypes.c_void_p * len(arrays))(*[a.ctypes.data for a in arrays])
            in_stride = (ctypes.c_long * len(arrays))(*[a.shape[1] if a.ndim == 2 else 0 for a in arrays])
            out_ptr = (ctypes.c_void_p * len(outputs))(*[o.ctypes.data for o in outputs])
            out_stride = (ctypes.c_long * len(outputs))(*self.sizes_out)
            status = self._eval_many(ctypes.c_long(n), in_ptr, in_stride, out_ptr, out_stride)
            if status != 0:
                raise RuntimeError(f"{self.function.name()} kernel failed with status {status}")
        else:
            mapped = self.function.map(n, "serial")
            cols = [a.T if a.ndim == 2 else a.reshape(-1, 1) for a in arrays]
            for o, value in zip(outputs, mapped(*cols)):
                o[:] = np.asarray(value).reshape(o.shape[1], n).T
        return outputs
