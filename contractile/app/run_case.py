"""One case as `contractile run` makes it: the model chosen, its options checked, the outcome written.

The CLI and every sweep worker call this; neither imports the other.
"""

from __future__ import annotations

from pathlib import Path

from contractile import results


class OptionError(ValueError):
    """A command-line option that does not apply to the chosen model."""


def run_model(model: str, scene, out_dir: Path, options: dict) -> dict:
    """Run `model` on `scene` with its `run_scene`. Each model is imported when asked for, so that
    a reduced run does not load scikit-fem, nor a full-field run CasADi's code generation."""
    if model == "fullfield":
        from contractile.fullfield.run import run_scene
    else:
        from contractile.reduced.run import run_scene
    return run_scene(scene, out_dir, **options)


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
