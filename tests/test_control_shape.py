"""The shape controller (control/shape_*.py): its map's fit and its lag's identification on known data,
the refusal of a target outside the reachable set, the lost plant, the example, and the closed loop on
the sheet against the goals.

The slow tests build the controller of circle-zones-a: its map (787 steady solves of the compiled
sheet at 8 rings, a few minutes cold, cached in the kernel cache) and its lag (four step responses of
the sheet rung), and the plant: the sheet FMU at 12 rings.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest

from contractile.control import ControlWarning, Controller, PlantLost, Tuning
from contractile.control.controller import UnreachableTarget
from contractile.control import shape_demo
from contractile.control.shape_loop import run
from contractile.control.shape_map import ShapeMap
from contractile.control.shape_model import ModelShapePlant, fit_lag

ROOT = Path(__file__).resolve().parents[1]


def synthetic_map(points: int = 3) -> tuple[ShapeMap, callable]:
    """A map of two inputs from a known function, quadratic in a and linear in the pressure (which the
    fit's pressure term holds exactly), on the grid compute() lays out."""
    limits = np.array([10.0, 15.0])

    def known(a, p):
        dp = p / 100.0 - 1.0
        return np.array([2 + a[0] - 0.5 * a[1] + 0.3 * a[0] * a[1] + dp * (1 + a[0] ** 2), a[0] - a[1],
                         0.1 * (a[0] - a[1]) ** 2, 5 - a[0] - a[1], -a[1] + dp, 1.0])

    fields, pressures = [], []
    for p, count in ((100.0, points), (80.0, 3), (120.0, 3)):
        for u in np.linspace(0, 1, count):
            for v in np.linspace(0, 1, count):
                fields.append(limits * np.sqrt([u, v]))
                pressures.append(p)
    fields, pressures = np.array(fields), np.array(pressures)
    values = np.array([known((f / 10) ** 2, p) for f, p in zip(fields, pressures)])
    return ShapeMap("synthetic", 8, limits, 100.0, fields, pressures, values), known


@pytest.mark.consistency
def test_the_map_fit_passes_through_its_grid_and_holds_a_linear_pressure_effect():
    """The spline through the grid at p₀ gives the grid's values to round-off; the pressure term
    (linear in p, quadratic in a) gives a known function of that form at other pressures and between
    the grid points to 1e-9 (a quadratic in a is what a cubic B-spline holds exactly)."""
    shape, known = synthetic_map(points=5)
    fit = shape.fit()
    at_p0 = np.isclose(shape.pressure_Pa, 100.0)
    assert np.abs(fit(shape.squared[at_p0]) - shape.values[at_p0, :-1]).max() < 1e-10
    a = np.array([[0.37, 1.21], [0.9, 0.05]])
    for p in (80.0, 111.0):
        assert np.abs(fit(a, p) - np.array([known(row, p)[:-1] for row in a])).max() < 1e-9


@pytest.mark.consistency
def test_the_map_fit_has_its_gain_on_either_side_of_a_field_bound():
    """At a field bound (a = 0 or its maximum), where the controller's plan sits, the fit's Jacobian is
    the known function's one-sided derivative whichever side round-off puts a (±1e-15): a spline clipped
    to its grid alone has no gain just outside and half of it on the bound, so that round-off in the
    plan decided what gain the QP saw (docs/control.md, "The first move")."""
    shape, known = synthetic_map(points=5)
    fit = shape.fit()

    def derivative(a, step=1e-6):  # one-sided, into the grid: the known function is quadratic in a
        inward = np.where(a > 0, -1.0, 1.0)
        columns = []
        for j in range(len(a)):
            e = np.zeros(len(a))
            e[j] = inward[j] * step
            columns.append(inward[j] * (-3 * known(a, 100.0) + 4 * known(a + e, 100.0) - known(a + 2 * e, 100.0))
                           / (2 * step))
        return np.array(columns).T[:-1]

    for corner in (np.zeros(2), fit.a_max, np.array([0.0, fit.a_max[1]])):
        expected = derivative(corner)
        for offset in (0.0, 1e-15, -1e-15):
            assert np.abs(fit.jacobian(corner + offset) - expected).max() < 1e-6, (corner, offset)


@pytest.mark.consistency
def test_the_lag_fit_recovers_a_known_instant_fraction_and_time():
    """fit_lag on responses the lag model itself makes (backward Euler at h, α 0.9 and 1.05, τ 0.3 s)
    gives α and τ back to 1e-6."""
    h, tau, alpha = 0.02, 0.3, np.array([0.9, 1.05])
    k = np.arange(0, 76)[:, None]
    response = alpha + (1 - alpha) * (1 - (1 + h / tau) ** -k)
    response[0] = 0.0
    y = np.column_stack([2 + 0.5 * response[:, 0], -1 - 0.2 * response[:, 1]])
    lag = fit_lag([y], h)
    assert abs(lag.tau_s[0] - tau) < 1e-6 and np.abs(lag.instant[:, 0] - alpha).max() < 1e-6


@pytest.fixture(scope="module")
def scene():
    return shape_demo.demo_scene()


@pytest.fixture(scope="module")
def controller_args():
    return ("sheet", shape_demo.MODEL_RESOLUTION, shape_demo.SAMPLE_S)


@pytest.fixture(scope="module")
def sheet_fmu(scene, tmp_path_factory):
    """The demo's plant: the sheet FMU of circle-zones-a at 12 rings (contractile.fmu.build)."""
    return shape_demo.build_plant_fmu(scene, tmp_path_factory.mktemp("sheet_fmu"))


@pytest.mark.slow
def test_a_target_outside_the_reachable_set_is_refused_with_a_clear_message(scene, controller_args):
    """A reference beyond the fields' reach at the margin floor: step() refuses it before any QP, naming
    the target, the nearest reachable shape and its fields; a reachable one is accepted with its recipe,
    whose fitted shape is the target within 0.1 % of each span."""
    controller = Controller(scene, *controller_args, shape_demo.default_tuning())
    ahead = np.tile([3.6, -2.8, -0.30], (controller.horizon, 1))
    with pytest.raises(UnreachableTarget, match=r"outside the reachable set .* nearest reachable shape is"):
        controller.step([2.38, 0.0, 0.0], ahead)
    assert controller.samples == 0 and controller.fallbacks_in_row == 0
    recipe = controller.check([2.8, -2.0, -0.17])[0]
    assert recipe.reachable and recipe.margin >= shape_demo.MARGIN_MIN and np.max(recipe.miss_of_span) < 1e-3
    with pytest.raises(ValueError, match="rung is sheet"):
        Controller(scene, "membrane", 8, 0.02)
    with pytest.raises(ValueError, match="must hold 10 finite rows"):
        controller.step([2.38, 0.0, 0.0], ahead[:, :2])


class FailingQP:
    """The controller's QP solver, reporting failure on the given calls (0-based)."""

    def __init__(self, inner, failing):
        self.inner, self.failing, self.calls, self._failed = inner, failing, 0, False

    def __call__(self, **kwargs):
        self._failed = self.calls in self.failing
        self.calls += 1
        return self.inner(**kwargs)

    def stats(self):
        return {"success": False} if self._failed else self.inner.stats()


@pytest.mark.slow
def test_consecutive_failed_solves_lose_the_plant(scene, controller_args):
    """Tuning.max_fallbacks = 3, every QP failing from sample 5 on: samples 5-6 fall back with a
    warning, sample 7 raises PlantLost naming the count."""
    controller = Controller(scene, *controller_args, Tuning(margin_min=3.5, move=10.0, effort=1.0, max_fallbacks=3))
    controller.nmpc.qp = FailingQP(controller.nmpc.qp, set(range(5, 1000)))
    plant = ModelShapePlant(controller.model, scene.load.pressure_Pa)
    with pytest.raises(PlantLost, match="3 QPs in a row failed"), pytest.warns(ControlWarning, match="the QP failed"):
        run(controller, plant, shape_demo.reference(plant.read().shape), 1.0)
    assert controller.samples == 7 and len(controller.messages) == 3


@pytest.mark.slow
def test_the_shape_example_runs_and_tracks(sheet_fmu):
    """examples/control_shape.py as a user runs it, on the sheet FMU stepped by fmpy: the last target
    held within 2 % of each output's span in the reference (RMS over its last 0.6 s, the goal's bound)."""
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "control_shape.py"), str(sheet_fmu)],
                          capture_output=True, text=True, cwd=tempfile.gettempdir())
    assert proc.returncode == 0, proc.stdout + proc.stderr
    line = proc.stdout.split("as fractions of the reference's span:")[1].splitlines()[0]
    fractions = [float(part.strip().rstrip("%")) for part in line.split(",")]
    assert len(fractions) == 3 and max(fractions) < 2.0, line


@pytest.mark.slow
def test_the_closed_loop_on_the_sheet_fmu_meets_the_tracking_goal_and_keeps_the_floor(scene, sheet_fmu):
    """The demo's task on the sheet FMU at 12 rings (the controller's model at 8): each output's RMS
    error after each step's first 0.3 s within 2 % of its span, no fallback, the FMU's margin above
    the floor."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ControlWarning)
        result = shape_demo.track(scene, fmu_path=sheet_fmu)
    s = result.summary()
    assert s["worst_rms_of_span"] <= 0.02, s
    assert s["fallbacks"] == 0 and s["min_margin"] >= shape_demo.MARGIN_MIN


@pytest.mark.slow
def test_the_closed_loop_meets_the_tracking_goal_with_the_lag_off_by_round_off_and_more(scene, sheet_fmu):
    """The task of the test above with the controller model's lag times off by each of
    shape_demo.LAG_ERRORS (round-off, 1e-6, 1e-3, 10 %): every output within 2 % of its span, no
    fallback, the FMU's margin above the floor, in every run. Before the fit's tangent continuation
    (shape_map.ShapeFit.symbolic) and the damped step (shape_demo.DAMPING) the height missed the goal
    at -5e-10 and at +10 % (docs/control.md, "The first move")."""
    worst = {}
    for error in shape_demo.LAG_ERRORS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ControlWarning)
            s = shape_demo.track(scene, fmu_path=sheet_fmu, lag_error=error).summary()
        worst[error] = (s["worst_rms_of_span"], s["fallbacks"], s["min_margin"])
    assert all(rms <= 0.02 and fallbacks == 0 and margin >= shape_demo.MARGIN_MIN
               for rms, fallbacks, margin in worst.values()), worst


def test_control_demo_refuses_a_scene_it_has_no_shape_task_for():
    """`contractile control demo --scene rect-a`: exit 2 naming the scene the shape demo runs on."""
    bad = subprocess.run([sys.executable, "-m", "contractile.app.cli", "control", "demo", "--scene", "rect-a"],
                         capture_output=True, text=True, cwd=tempfile.gettempdir())
    assert bad.returncode == 2 and "the shape demo runs on 'circle-zones-a'" in bad.stderr


@pytest.mark.slow
def test_control_demo_on_circle_zones_a_prints_the_figures_and_plots(tmp_path, sheet_fmu):
    """`contractile control demo --scene circle-zones-a --plot P --fmu F`, as a user runs it (without
    --fmu it builds the same FMU itself)."""
    proc = subprocess.run([sys.executable, "-m", "contractile.app.cli", "control", "demo", "--scene", "circle-zones-a",
                           "--plot", str(tmp_path / "shape.png"), "--fmu", str(sheet_fmu)], capture_output=True,
                          text=True, cwd=tempfile.gettempdir())
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "RMS error after each step's first 0.3 s, position" in proc.stdout
    assert (tmp_path / "shape.png").stat().st_size > 10_000
