"""The shape map: the relaxed steady (height, peak position, centre slope) over every zone's fields.

On a grid in the squared fields a_j = (E_j / E_ref)², E_ref = nmpc.FIELD_REF_MV (the law depends on E²),
each point's relaxed steady state is solved on the compiled sheet (reduced/native_sheet.py,
its load path from the flat sheet, every state's stability verified); a point whose path
stalls (a limit point) is NaN. Each point records the peak height [mm], the peak's position
along the centerline x [mm], the slope dw/dx at the centre, the pull-in margin and the
smallest principal stress [kPa] (reduced/sheet_run.py's quantities). The full grid is at the
scene's pressure; coarser grids at other pressures give the map's pressure dependence.

From the grid, `fit` gives the map as a cubic B-spline through the grid at the scene's pressure
(in a), plus a pressure term linear in p / p₀ − 1 and quadratic in a fitted to the other
pressures, usable in numpy and CasADi (the controller's model, shape_model.py).
`recipe(target)` finds the fields that reach a target shape: the smallest a·1 (electrostatic
energy) whose fitted shape is the target, with the margin above the floor and the fields within
their bounds (SLSQP from the STARTS nearest grid points); a target it cannot meet within the
tolerance is outside the reachable set. Points whose centerline has two humps
(a strong fiber field in both zones) are left out of the fit and of the reachable set: there the
peak's position jumps between the humps.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.optimize import minimize

from contractile.control.nmpc import FIELD_REF_MV
from contractile.kernels import cache_dir
from contractile.reduced.native import NativeLimit
from contractile.reduced.native_sheet import NativeSheet, sheet_source_key
from contractile.reduced.sheet_run import run_sheet_native

OUTPUTS = ("height_mm", "position_mm", "slope", "margin", "stress_kPa", "humps")
SHAPE = 3  # the first three outputs are the tracked shape
DEGREE, PRESSURE_DEGREE = 4, 2  # of the fit in the squared fields, and of its pressure term
STARTS = 6  # grid points the recipe starts from
TOLERANCE = 0.01  # a target is reached when its fitted shape misses by at most this fraction of each span


def with_fields(scene, fields_MV, pressure_Pa: float | None = None):
    """The scene with its zones' fields set, per zone (matrix, fiber) [MV/m], and its pressure."""
    fields = np.asarray(fields_MV, dtype=float).reshape(len(scene.zones), 2)
    zones = tuple(dataclasses.replace(z, matrix_field_MV_per_m=float(m), fiber_field_MV_per_m=float(f))
                  for z, (m, f) in zip(scene.zones, fields))
    load = scene.load if pressure_Pa is None else dataclasses.replace(scene.load, pressure_Pa=float(pressure_Pa))
    return dataclasses.replace(scene, zones=zones, load=load, protocol=dataclasses.replace(scene.protocol, steady=True))


def shape_of(native: NativeSheet, scene) -> np.ndarray:
    """The OUTPUTS of the scene's relaxed steady state on the compiled sheet; NaN past a limit point."""
    try:
        result = run_sheet_native(scene, native)
    except NativeLimit:
        return np.full(len(OUTPUTS), np.nan)
    w = result["centerline"]["w_m"]
    humps = int(np.sum((w[1:-1] > w[:-2]) & (w[1:-1] >= w[2:])))
    return np.array([1e3 * result["peak_deflection_m"], 1e3 * result["peak_position_m"]["x"], result["slope_center"],
                     native.outputs()["pullin_margin"], 1e-3 * result["min_principal_stress_Pa"], humps])


def field_max(zones: int, matrix_max_MV: float, fiber_max_MV: float) -> np.ndarray:
    return np.tile([matrix_max_MV, fiber_max_MV], zones)


@dataclass
class ShapeMap:
    scene_name: str
    resolution: int
    field_max_MV: np.ndarray  # per input (zone by zone: matrix, fiber)
    pressure0_Pa: float  # the scene's pressure: the fit's p₀
    fields_MV: np.ndarray  # (points, inputs)
    pressure_Pa: np.ndarray  # (points,)
    values: np.ndarray  # (points, OUTPUTS); NaN past a limit point

    @property
    def squared(self) -> np.ndarray:
        return (self.fields_MV / FIELD_REF_MV) ** 2

    @property
    def single_hump(self) -> np.ndarray:
        """Points whose centerline has one maximum: where the peak's position is a smooth function of
        the fields (with two humps, a strong fiber field in both zones, it jumps between them)."""
        return np.all(np.isfinite(self.values), axis=1) & (np.nan_to_num(self.values[:, -1]) == 1)

    @property
    def at_scene_pressure(self) -> np.ndarray:
        return np.isclose(self.pressure_Pa, self.pressure0_Pa) & self.single_hump

    def spans(self) -> np.ndarray:
        """The range of each shape output over the map at the scene's pressure."""
        return np.ptp(self.values[self.at_scene_pressure, :SHAPE], axis=0)

    def fit(self) -> "ShapeFit":
        """The map at the scene's pressure as a cubic B-spline through its grid (CasADi's interpolant, in a),
        the two-hump points filled by the polynomial fit; the pressure's effect the polynomial's dp terms
        fitted to what the spline leaves at the other pressures."""
        ok = self.single_hump
        dp = self.pressure_Pa / self.pressure0_Pa - 1.0
        polynomial = np.linalg.lstsq(features(self.squared[ok], dp[ok]), self.values[ok, :-1], rcond=None)[0]
        at_p0 = np.isclose(self.pressure_Pa, self.pressure0_Pa)
        a, values = self.squared[at_p0], self.values[at_p0, :-1].copy()
        humped = ~ok[at_p0]
        values[humped] = features(a[humped], np.zeros(humped.sum())) @ polynomial
        axes = [np.unique(a[:, j]) for j in range(a.shape[1])]
        index = np.stack([np.searchsorted(axis, a[:, j]) for j, axis in enumerate(axes)], axis=1)
        grid = np.full([len(axis) for axis in axes] + [values.shape[1]], np.nan)
        grid[tuple(index.T)] = values
        if np.isnan(grid).any():
            raise ValueError("the map's points at the scene's pressure do not fill a grid")
        spline = ca.interpolant("shape_map", "bspline", [list(axis) for axis in axes],
                                np.moveaxis(grid, -1, 0).ravel(order="F"))
        off = ok & ~at_p0
        n_p = len(exponents(a.shape[1], PRESSURE_DEGREE))
        left = self.values[off, :-1] - np.array([np.array(spline(row)).ravel() for row in self.squared[off]])
        pressure = np.linalg.lstsq(features(self.squared[off], dp[off])[:, -n_p:], left, rcond=None)[0]
        kept = ok & at_p0
        return ShapeFit(self.pressure0_Pa, self.field_max_MV, spline, pressure, self.spans(), self.squared[kept],
                        self.values[kept, :-1])

    def save(self, path):
        np.savez(path, scene_name=self.scene_name, resolution=self.resolution, field_max_MV=self.field_max_MV,
                 pressure0_Pa=self.pressure0_Pa, fields_MV=self.fields_MV, pressure_Pa=self.pressure_Pa,
                 values=self.values)

    @classmethod
    def load(cls, path) -> "ShapeMap":
        with np.load(path) as f:
            return cls(str(f["scene_name"]), int(f["resolution"]), f["field_max_MV"], float(f["pressure0_Pa"]),
                       f["fields_MV"], f["pressure_Pa"], f["values"])


def exponents(inputs: int, degree: int = DEGREE) -> list[tuple[int, ...]]:
    """The monomials' exponents of `inputs` variables up to `degree`, constant first."""
    return [e for d in range(degree + 1) for e in itertools.product(range(d + 1), repeat=inputs) if sum(e) == d]


def features(a, dp):
    """Rows [monomials(a) to DEGREE, dp · monomials(a) to PRESSURE_DEGREE] (numpy or CasADi)."""
    if isinstance(a, (ca.SX, ca.MX)):
        n = a.numel()
        return ca.vertcat(*[_monomial(a, e) for e in exponents(n)],
                          *[dp * _monomial(a, e) for e in exponents(n, PRESSURE_DEGREE)]).T
    a = np.atleast_2d(a)

    def terms(degree):
        return np.column_stack([np.prod(a ** np.array(e), axis=1) for e in exponents(a.shape[1], degree)])

    return np.hstack([terms(DEGREE), np.asarray(dp).reshape(-1, 1) * terms(PRESSURE_DEGREE)])


def _monomial(a, e):
    out = ca.DM(1.0)
    for i, k in enumerate(e):
        for _ in range(k):
            out = out * a[i]
    return out


@dataclass
class Recipe:
    target: np.ndarray  # (height mm, position mm, slope)
    fields_MV: np.ndarray
    shape: np.ndarray  # the fitted shape at those fields
    margin: float
    stress_kPa: float
    miss_of_span: np.ndarray  # |shape − target| / span per output
    reachable: bool

    def as_dict(self) -> dict:
        return {"target": self.target.tolist(), "fields_MV": self.fields_MV.tolist(), "shape": self.shape.tolist(),
                "margin": self.margin, "stress_kPa": self.stress_kPa, "miss_of_span": self.miss_of_span.tolist(),
                "reachable": self.reachable}


@dataclass
class ShapeFit:
    pressure0_Pa: float
    field_max_MV: np.ndarray
    spline: ca.Function  # a -> OUTPUTS (less the humps) at p₀
    pressure_coefficients: np.ndarray  # (monomials of a to PRESSURE_DEGREE, outputs): the dp terms
    spans: np.ndarray  # of the shape outputs over the map
    grid_a: np.ndarray  # the single-hump grid points at p₀: squared fields (points, inputs)
    grid_y: np.ndarray  # and their OUTPUTS

    def __post_init__(self):
        a, p = ca.MX.sym("a", self.inputs), ca.MX.sym("p")
        self._spline_slope = ca.Function("shape_map_slope", [a], [ca.jacobian(self.spline(a), a)])
        y = self.symbolic(a, p)
        self._function = ca.Function("fitted_map", [a, p], [y, ca.jacobian(y, a)])

    @property
    def inputs(self) -> int:
        return len(self.field_max_MV)

    @property
    def a_max(self) -> np.ndarray:
        return (self.field_max_MV / FIELD_REF_MV) ** 2

    def __call__(self, a, pressure_Pa=None) -> np.ndarray:
        """OUTPUTS at squared fields a (rows), numpy."""
        p = self.pressure0_Pa if pressure_Pa is None else pressure_Pa
        rows = np.atleast_2d(a)
        ps = np.broadcast_to(p, (len(rows),))
        return np.array([np.array(self._function(row, pp)[0]).ravel() for row, pp in zip(rows, ps)])

    def jacobian(self, a) -> np.ndarray:
        """d OUTPUTS / da at the scene's pressure."""
        return np.array(self._function(a, self.pressure0_Pa)[1])

    def symbolic(self, a, pressure_Pa):
        """OUTPUTS as a CasADi column at squared fields a and a pressure (both symbolic): the spline
        S in a within its grid, continued beyond it along its tangent at the grid's edge (a B-spline
        extrapolates wildly), y = S(c) + S'(c) (a − c), c = a clipped to the grid, plus the pressure
        terms. dy/da = S'(c) whichever side of a bound round-off puts a: a clipped spline alone has no
        gain outside, half of it on the bound (docs/control.md, "The first move")."""
        inside = ca.fmin(ca.fmax(a, 0), ca.DM(self.a_max))
        dp = pressure_Pa / self.pressure0_Pa - 1.0
        terms = ca.vertcat(*[_monomial(a, e) for e in exponents(self.inputs, PRESSURE_DEGREE)])
        # its slope's own derivative is multiplied by a − c = 0 inside and dc/da = 0 outside: left out of the AD
        tangent = ca.no_grad(self._spline_slope(inside)) @ (a - inside)
        return self.spline(inside) + tangent + dp * (ca.DM(self.pressure_coefficients).T @ terms)

    def recipe(self, target, margin_min: float, start=None, tolerance: float = TOLERANCE) -> Recipe:
        """The least-energy fields that give `target` (height mm, position mm, slope) at the scene's
        pressure with the fitted margin >= margin_min; `reachable` False where the best miss of an
        output exceeds `tolerance` of its span."""
        target = np.asarray(target, dtype=float)
        scale = tolerance * self.spans

        def miss(a):
            return (self(a)[0, :SHAPE] - target) / scale

        def miss_jacobian(a):
            return self.jacobian(a)[:SHAPE] / scale[:, None]

        if start is None:  # the grid points nearest the target that keep the margin, in units of the spans
            distance = np.linalg.norm((self.grid_y[:, :SHAPE] - target) / self.spans, axis=1)
            distance[self.grid_y[:, 3] < margin_min] = np.inf
            starts = [np.zeros(self.inputs), *self.grid_a[np.argsort(distance)[:STARTS]]]
        else:
            starts = [np.asarray(start, dtype=float)]
        constraints = [{"type": "ineq", "fun": lambda a: self(a)[0, 3] - margin_min,
                        "jac": lambda a: self.jacobian(a)[3]}]
        bounds = list(zip(np.zeros(self.inputs), self.a_max))
        best, best_cost = None, (np.inf, np.inf)
        for a0 in starts:  # first the closest shape, then, among those within tolerance, the least energy
            closest = minimize(lambda a: np.sum(miss(a) ** 2), a0, jac=lambda a: 2 * miss(a) @ miss_jacobian(a),
                               bounds=bounds, constraints=constraints, method="SLSQP",
                               options={"maxiter": 200, "ftol": 1e-12})
            a = closest.x
            if np.max(np.abs(miss(a))) <= 1.0:
                lean = minimize(lambda a: np.sum(a) / np.sum(self.a_max), a, jac=lambda a: np.ones_like(a) /
                                np.sum(self.a_max), bounds=bounds, method="SLSQP",
                                constraints=constraints + [{"type": "eq", "fun": miss, "jac": miss_jacobian}],
                                options={"maxiter": 200, "ftol": 1e-12})
                if lean.success and np.max(np.abs(miss(lean.x))) <= 1e-3:
                    a = lean.x
            cost = (max(np.max(np.abs(miss(a))), 1.0), np.sum(a))  # within tolerance: the least energy wins
            if cost < best_cost:
                best, best_cost = a, cost
        a = np.clip(best, 0.0, self.a_max)
        y = self(a)[0]
        off = np.abs(y[:SHAPE] - target) / self.spans
        return Recipe(target, FIELD_REF_MV * np.sqrt(a), y[:SHAPE], float(y[3]), float(y[4]), off,
                      bool(np.all(off <= tolerance * (1 + 1e-6)) and y[3] >= margin_min - 1e-6))


def compute(scene, resolution: int = 8, points: int = 5, matrix_max_MV: float = 10.0, fiber_max_MV: float = 15.0,
            pressure_factors=(0.8, 1.2), pressure_points: int = 3, progress=None) -> ShapeMap:
    """The grid: `points` per input in a = (E / E_ref)² at the scene's pressure, `pressure_points` per input
    at each of the scene's pressure times `pressure_factors`."""
    if scene.is_axisymmetric or not scene.zones:
        raise ValueError(f"scene {scene.name!r} has no zones that break the symmetry: the shape map is for a "
                         "non-axisymmetric scene's zones (the peak's height alone: static_map.py)")
    limits = field_max(len(scene.zones), matrix_max_MV, fiber_max_MV)
    native = NativeSheet(with_fields(scene, limits / 2), resolution)
    p0 = scene.load.pressure_Pa
    rows, pressures = [], []
    for factor, count in [(1.0, points)] + [(f, pressure_points) for f in pressure_factors]:
        fractions = np.linspace(0.0, 1.0, count)
        for combo in itertools.product(fractions, repeat=len(limits)):
            rows.append(limits * np.sqrt(np.array(combo)))
            pressures.append(p0 * factor)
    values = []
    for k, (fields, pressure) in enumerate(zip(rows, pressures)):
        values.append(shape_of(native, with_fields(scene, fields, pressure)))
        if progress is not None:
            progress(k + 1, len(rows))
    return ShapeMap(scene.name, resolution, limits, p0, np.array(rows), np.array(pressures), np.array(values))


def shape_map(scene, resolution: int = 8, points: int = 5, matrix_max_MV: float = 10.0, fiber_max_MV: float = 15.0,
              pressure_points: int = 3) -> ShapeMap:
    """compute, cached on disk (contractile.kernels.cache_dir) by what decides it: the sheet's source key,
    the grid and the bounds."""
    key = repr((sheet_source_key(scene, resolution), points, matrix_max_MV, fiber_max_MV, pressure_points, OUTPUTS))
    path = cache_dir() / f"shape_map_{hashlib.sha256(key.encode()).hexdigest()[:16]}.npz"
    if path.exists():
        return ShapeMap.load(path)
    found = compute(scene, resolution, points, matrix_max_MV, fiber_max_MV, pressure_points=pressure_points)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    found.save(tmp)
    tmp.replace(path)
    return found


def plot(shape: ShapeMap, path, margin_min: float, recipes=(), title: str = ""):
    """The reachable set at the scene's pressure: height against position and slope against
    position, each grid point coloured by its margin, those below the floor greyed; the recipes' targets."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = shape.at_scene_pressure
    y = shape.values[ok]
    kept = y[:, 3] >= margin_min
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    for ax, (i, j, label) in zip(axes, ((1, 0, "peak height [mm]"), (1, 2, "slope dw/dx at the centre [-]"))):
        ax.scatter(y[~kept, i], y[~kept, j], s=8, c="0.8", label=f"margin < {margin_min:g}")
        dots = ax.scatter(y[kept, i], y[kept, j], s=10, c=y[kept, 3], cmap="viridis", label="grid point (steady)")
        for r in recipes:
            ax.plot(r.target[i], r.target[j], "r*" if r.reachable else "kx", ms=11)
        ax.set_xlabel("peak position x along the centerline [mm]")
        ax.set_ylabel(label)
    fig.colorbar(dots, ax=axes[1], label="pull-in margin")
    axes[0].plot([], [], "r*", label="target reached by its recipe")
    axes[0].plot([], [], "kx", label="target outside the reachable set")
    axes[0].legend(fontsize=8, loc="best")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
