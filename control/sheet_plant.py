"""The sheet plants the shape controller drives: the 2D sheet rung stepped in Python, or its FMU.

SheetPlant: the sheet rung (reduced/sheet.py) with its viscous states, one backward-Euler
step per sample (reduced/sheet_transient.py's step, the fields and pressure held), from the
relaxed passive state with each layer's viscous state at rest (q = ½ ln I4, docs/theory.md §6).
A step whose Newton fails is retried in halves, the fields ramped over it. Its outputs are
those the sheet FMU gives: the peak, its position (x, y), the volume, the centre's slope dw/dx,
the smallest principal stress and the pull-in margin, the smallest eigenvalue of the scaled
tangent's symmetric part against the nodes' area weights (reduced/sheet_codegen.py's scaling,
the runtime's definition), at the viscous states held.

SheetFMUPlant: the sheet FMU (contractile fmu build --scene ...) stepped by fmpy, inputs and
outputs by name.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.sparse.linalg import splu

from contractile.control.model import MV
from contractile.control.plant import close_fmu
from contractile.fmu.host import open_fmu
from contractile.reduced.sheet import LAYERS, NODE_DOFS, SheetProblem, SheetRung
from contractile.reduced.sheet_codegen import element_zones, sheet_input_names
from contractile.reduced.sheet_run import sheet_quantities
from contractile.reduced.sheet_steady import NoConvergence, SheetState, follow

OUTPUT_NAMES = ("peak_deflection", "peak_x", "peak_y", "volume", "slope_center", "min_principal_stress", "pullin_margin")


@dataclass
class ShapeMeasurement:
    peak_m: float
    peak_x_m: float
    peak_y_m: float
    volume_m3: float
    slope: float  # dw/dx at the centre [-]
    min_principal_stress_Pa: float
    pullin_margin: float

    @property
    def shape(self) -> np.ndarray:
        """What the shape controller tracks: (height [mm], position x [mm], slope [-])."""
        return np.array([1e3 * self.peak_m, 1e3 * self.peak_x_m, self.slope])


def zone_count(scene) -> int:
    return len(scene.zones)


class SheetPlant:
    """The sheet rung of `scene` at `resolution`, with its viscous states, stepped every h [s]."""

    def __init__(self, scene, resolution: int, h: float, margin: bool = True):
        self.scene, self.h, self.with_margin = scene, h, margin
        full = SheetProblem.from_scene(scene, resolution, relaxed=False)
        self.zones = element_zones(scene, full)
        self.rung = SheetRung(dataclasses.replace(full, matrix_field=np.zeros_like(full.matrix_field),
                                                  fiber_field=np.zeros_like(full.fiber_field)))
        self.pressure = scene.load.pressure_Pa
        passive = SheetRung(dataclasses.replace(self.rung.problem, params=scene.material.law_vector(
            scene.load.field_mode, relaxed=True)))
        self.x, _ = follow(passive, None, "pressure")
        I4 = passive.outputs(self.x)["I4"]
        self.q = 0.5 * np.log(np.where(I4 > 0, I4, 1.0))  # no fibers (I4 = 0): q stays 0
        self.fields = np.zeros(2 * len(scene.zones))
        self.eta = scene.material.eta_bar_s
        P = self.rung.problem
        self._scale = np.where(P.free % NODE_DOFS < 3, P.mesh.half_length, 1.0)
        area = np.zeros(len(P.mesh.nodes))
        np.add.at(area, P.mesh.triangles.ravel(), np.repeat(np.abs(P.mesh.reference_areas) / 3, 3))
        self._weights = np.where(P.free % NODE_DOFS < 3, area[P.free // NODE_DOFS] / area.sum(), 0.0)
        self.time = 0.0

    @property
    def input_names(self) -> tuple[str, ...]:
        return sheet_input_names(self.scene)[1:]

    def _set(self, fields_MV, pressure_Pa):
        P, E = self.rung.problem, MV * np.asarray(fields_MV, dtype=float)
        inside = self.zones >= 0
        P.matrix_field[:], P.fiber_field[:] = 0.0, 0.0
        P.matrix_field[inside], P.fiber_field[inside] = E[2 * self.zones[inside]], E[2 * self.zones[inside] + 1]
        P.pressure = pressure_Pa

    def _step(self, x, q, dt, fields_before, fields, pressure, depth=0):
        self._set(fields, pressure)
        try:
            return _be_step(self.rung, x, q, dt / self.eta)
        except (NoConvergence, RuntimeError):
            if depth >= 4:
                raise NoConvergence(f"the sheet plant found no state at fields {np.round(fields, 3)} MV/m, "
                                    f"{pressure:g} Pa (past a limit point?)") from None
        middle = (np.asarray(fields_before) + np.asarray(fields)) / 2
        x, q = self._step(x, q, dt / 2, fields_before, middle, pressure, depth + 1)
        return self._step(x, q, dt / 2, middle, fields, pressure, depth + 1)

    def read(self) -> ShapeMeasurement:
        quantities = sheet_quantities(SheetState(self.rung, self.x, 0), q=self.q)
        return ShapeMeasurement(quantities["peak_deflection_m"], quantities["peak_position_m"]["x"],
                                quantities["peak_position_m"]["y"], quantities["volume_m3"], quantities["slope_center"],
                                quantities["min_principal_stress_Pa"], self.margin() if self.with_margin else np.nan)

    def margin(self) -> float:
        """The smallest eigenvalue of the scaled tangent's symmetric part against the area weights."""
        P = self.rung.problem
        K = self.rung.residual_and_jacobian(self.x, q=self.q)[1].toarray()
        K = self._scale[:, None] * (K + K.T) / 2 * self._scale / (P.params[0] * P.thickness * P.mesh.half_length**2)
        # λ of K v = λ M v with M = diag(weights) singular on the directors: 1/λ is the largest of M v = μ K v
        mu = scipy.linalg.eigh(np.diag(self._weights), K, eigvals_only=True, subset_by_index=[len(K) - 1, len(K) - 1])
        return float(1.0 / mu[0])

    def advance(self, fields_MV, pressure_Pa: float | None = None) -> ShapeMeasurement:
        """One sample under the zones' fields [MV/m] (per zone: matrix, fiber) and the pressure held."""
        fields = np.asarray(fields_MV, dtype=float)
        if fields.shape != self.fields.shape or not np.all(np.isfinite(fields)):
            raise ValueError(f"the sheet plant takes {len(self.fields)} finite fields (per zone: matrix, fiber), "
                             f"got {fields_MV!r}")
        pressure = self.pressure if pressure_Pa is None else pressure_Pa
        self.x, self.q = self._step(self.x, self.q, self.h, self.fields, fields, pressure)
        self.fields = fields
        self.time += self.h
        return self.read()

    def close(self):
        pass


def _be_step(rung: SheetRung, x, q_n, h, max_iter: int = 20):
    """One backward-Euler step of length h = Δt/η̄ (reduced/sheet_transient.py's step, with a
    divergence guard: a field jump can take Newton away)."""
    P = rung.problem
    tol = 1e-10 * max(abs(P.pressure), 1e-3) * P.mesh.half_length * P.thickness
    for _ in range(max_iter):
        r, K, q = rung.step_residual_and_jacobian(x, q_n, h)
        if not np.all(np.isfinite(r)):
            raise NoConvergence("the residual is not finite")
        if np.abs(r).max() <= tol:
            return x, q.reshape(-1, LAYERS)
        dx = splu(K).solve(-r)
        if np.abs(dx).max() > 10 * P.mesh.half_length:  # as reduced/sheet_steady.py's newton
            raise NoConvergence("Newton diverged")
        x = x + dx
        if np.abs(dx).max() <= 1e-12 * P.mesh.half_length:
            return x, rung.step_residual_and_jacobian(x, q_n, h)[2].reshape(-1, LAYERS)
    raise NoConvergence(f"a backward-Euler step did not converge in {max_iter} Newton iterations")


class SheetFMUPlant:
    """The sheet FMU (FMI 2, Co-Simulation) at the scene's relaxed passive state, stepped every h [s]."""

    def __init__(self, path, scene, h: float):
        self._opened = open_fmu(path, "CoSimulation", instance="plant")
        self.fmu, self.description = self._opened.slave, self._opened.description
        try:
            refs = {v.name: v.valueReference for v in self.description.modelVariables}
            names = sheet_input_names(scene)
            missing = [n for n in (*names, *OUTPUT_NAMES) if n not in refs]
            if missing:
                raise ValueError(f"the FMU at {path} lacks the sheet's variables {missing}")
            self._inputs, self._outputs = [refs[n] for n in names], [refs[n] for n in OUTPUT_NAMES]
            self.h, self.time, self.pressure = h, 0.0, scene.load.pressure_Pa
            self.fields = np.zeros(len(names) - 1)
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.setReal(self._inputs, [self.pressure, *self.fields])
            self.fmu.enterInitializationMode()
            self.fmu.exitInitializationMode()
        except BaseException:  # a wrong FMU or a refused start: the instance freed, its unpacked folder removed
            self._opened.close()
            raise

    def read(self) -> ShapeMeasurement:
        return ShapeMeasurement(*self.fmu.getReal(self._outputs))

    def advance(self, fields_MV, pressure_Pa: float | None = None) -> ShapeMeasurement:
        pressure = self.pressure if pressure_Pa is None else pressure_Pa
        self.fields = np.asarray(fields_MV, dtype=float)
        self.fmu.setReal(self._inputs, [pressure, *(MV * self.fields)])
        self.fmu.doStep(self.time, self.h)
        self.time += self.h
        return self.read()

    def close(self):
        close_fmu(self.fmu, self._opened)
