"""One case as `contractile run` makes it: the model chosen, its options checked, the outcome written.

The CLI and every sweep worker call this; neither imports the other. A sweep's
reduced cases take the compiled path (run_case_compiled), which writes the same
files to the agreement docs/sweep.md measures.
"""

from __future__ import annotations

from pathlib import Path

from contractile import results
from contractile.fullfield import run as fullfield_run
from contractile.reduced import run as reduced_run
from contractile.reduced.native import NativeLimit, NativeModel, structure_of
from contractile.reduced.native_sheet import NativeSheet, sheet_structure_of
from contractile.reduced.run import DEFAULT_NODES, SHEET_RUNG, check_run, resolve_rung, run_native
from contractile.reduced.sheet_run import DEFAULT_RESOLUTION, check_sheet, run_sheet_native


class OptionError(ValueError):
    """A command-line option that does not apply to the chosen model."""


def run_model(model: str, scene, out_dir: Path, options: dict) -> dict:
    """Run `model` on `scene` with its `run_scene`."""
    return (fullfield_run if model == "fullfield" else reduced_run).run_scene(scene, out_dir, **options)


MODEL_OPTIONS = {"fullfield": ("mesh",), "reduced": ("rung", "nodes", "past_limit", "orientation_average")}


def model_options(model: str, given: dict) -> dict:
    """The options given (None: not given) that `model` takes; OptionError names one it does not."""
    allowed = MODEL_OPTIONS[model]
    for key, value in given.items():
        if value is not None and key not in allowed:
            raise OptionError(f"--{key.replace('_', '-')} is not an option of the {model} model (it takes "
                              f"{', '.join('--' + a.replace('_', '-') for a in allowed)})")
    return {k: v for k, v in given.items() if v is not None}


def run_case(model: str, scene, out_dir: Path, options: dict) -> tuple[str, Path, object]:
    """One run as `contractile run` makes it, its outcome written atomically into `out_dir`:
    ("result", result.json, the result) or ("limit", limit.json, the LimitPointReached).
    Other failures raise, and leave neither file."""
    results.clear_outputs(out_dir)  # a rerun leaves no file of the previous one beside its own
    try:
        result = run_model(model, scene, out_dir, options)
    except results.LimitPointReached as limit:
        return "limit", results.write_limit(out_dir, scene.name, model, limit), limit
    return "result", results.write_result(out_dir, result), result


class CompiledModels:
    """The compiled reduced models of one process (a sweep's worker), one per structure
    (reduced.native.structure_of), rung, nodes and families: each is compiled, or loaded
    from the kernel cache, once, then serves every case of its structure. A model is built
    from `canonical` (the sweep's scene as read) where it has the case's structure, so that
    every worker, and every run of the sweep, loads the same library from the cache; each case
    of that structure then continues from canonical's relaxed state (NativeModel.relaxed_start),
    the same start for every case wherever it runs, so that its numbers do not depend on what
    the worker solved before. Other structures start each case cold."""

    def __init__(self):
        self._models = {}

    def for_scene(self, scene, rung: str, nodes: int, families: int = 1, canonical=None):
        """The model of the scene's structure and the start its cases continue from (None: cold)."""
        key = (structure_of(scene), rung, nodes, families)
        if key not in self._models:
            spec_scene = canonical is not None and structure_of(canonical) == key[0]
            model = NativeModel(canonical if spec_scene else scene, nodes, rung, families=families)
            try:
                start = model.relaxed_start() if spec_scene else None
            except (NativeLimit, ValueError):  # canonical's own state unreachable, or outside the model's range
                start = None
            self._models[key] = model, start
        return self._models[key]

    def sheet_for(self, scene, resolution: int, canonical=None) -> NativeSheet:
        """The compiled sheet of the scene's structure (reduced.native_sheet.sheet_structure_of) at `resolution`,
        built from `canonical` where it has that structure (one library for the sweep); every case starts
        cold (the runtime's load path from the flat sheet), so that its numbers depend on it alone."""
        key = ("sheet", sheet_structure_of(scene), resolution)
        if key not in self._models:
            same = canonical is not None and sheet_structure_of(canonical) == key[1]
            self._models[key] = NativeSheet(canonical if same else scene, resolution)
        return self._models[key]


def _python_only(scene, options: dict) -> str | None:
    """Why a reduced case needs the Python path, None when the compiled path serves it."""
    if not scene.protocol.steady:
        return "the time protocol (the compiled path serves steady cases)"
    if options.get("past_limit"):
        return "--past-limit (continuation beyond a limit point)"
    if options.get("orientation_average"):
        return "--orientation-average"
    return None


def run_case_compiled(scene, out_dir: Path, options: dict, models: CompiledModels,
                      canonical=None) -> tuple[str, Path, object, dict]:
    """A reduced case as run_case writes it, solved on the compiled path (reduced.run.run_native)
    where it serves the case; else, or where it stops (a limit point, whose location the Python
    path's continuation gives; a parameter outside the compiled model's range), on the Python
    path. Returns run_case's triple and {"path": "compiled"|"python", "why": the reason for Python}."""
    options = model_options("reduced", options)
    rung = resolve_rung(scene, options.get("rung"))
    why = _python_only(scene, options)
    if why is None:
        try:
            if rung == SHEET_RUNG:
                resolution = options.get("nodes", DEFAULT_RESOLUTION[scene.geometry.shape])
                check_sheet(scene, resolution)  # bad input is the same error on either path
                result = run_sheet_native(scene, models.sheet_for(scene, resolution, canonical=canonical))
            else:
                nodes = options.get("nodes", DEFAULT_NODES)
                check_run(scene, rung, nodes)
                model, start = models.for_scene(scene, rung, nodes, canonical=canonical)
                result = run_native(scene, model, initial=start)
        except NativeLimit as stop:
            why = f"the compiled path stopped ({stop}); the Python path locates the limit point"
        except results.SceneNotModelled:
            raise
        except ValueError as err:  # a parameter or input outside the compiled model's range
            why = f"the compiled path refused the case ({err})"
        except RuntimeError as err:  # no C compiler, or the compiler failed
            why = f"the compiled path could not be built ({err})"
        else:
            results.clear_outputs(out_dir)
            return "result", results.write_result(out_dir, result), result, {"path": "compiled"}
    return (*run_case("reduced", scene, out_dir, options), {"path": "python", "why": why})

