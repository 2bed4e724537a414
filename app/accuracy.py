"""The cheap models' errors against the full-field reference: the FMU's numbers, and the time measures.

`contractile.reduced.native` (and `native_sheet`, the sheet rung's) runs the C code and the
integrator that the FMU carries, so its steady peak and step response are the FMU's. One function for the default FMU's accuracy,
used by `contractile fmu build`, `contractile report`, the tests and benchmarks/fmu.py; and the
errors of any model's step response against the reference's (`time_errors`): t90 (judged only where
well conditioned: quantities.poorly_conditioned), the viscous remainder's time constant, the
instantaneous fraction (a difference) and the normalized response's largest distance.
"""

from __future__ import annotations

import json
from pathlib import Path

from contractile import quantities
from contractile.reduced.native import NativeModel
from contractile.reduced.native_sheet import NativeSheet
from contractile.reduced.run import SHEET_RUNG
from contractile.reduced.sheet_codegen import is_viscous
from contractile.reference import reference_dir
from contractile.scene import load_scene

DIFFERENCES = {"instant_fraction", "response_distance"}  # an absolute difference of fractions; the others relative


def response_curve(t_s, w, t_on_s: float, w_before: float, w_final: float) -> tuple[list, list]:
    """(times after the step, normalized response) of the samples from the step on: a record whose
    first sample at or after t_on_s is the value just after the step."""
    pairs = [(t - t_on_s, f) for t, f in zip(t_s, quantities.normalized_response(w, w_before, w_final)) if t >= t_on_s]
    return [p[0] for p in pairs], [p[1] for p in pairs]


def record_curve(time: dict, final: float) -> tuple[float, tuple[list, list]]:
    """(t_on, response_curve) of a result's `time` record (docs/theory.md §8): t_s repeats the
    step's time, the first sample the state before it and the second the state just after."""
    t, w = time["t_s"], time["peak_deflection_m"]
    after = next(i for i in range(1, len(t)) if t[i] == t[i - 1])
    return t[after], response_curve(t[after:], w[after:], t[after], w[after - 1], final)


def reference_time(data: dict) -> dict:
    """The committed time protocol's measures [SI] and its normalized response from the step on
    (`response`: times after the step, fraction). A file written before viscous_tau_s was a result
    key gets it from its stored curve, by the full field's own crossings (step_response_quadratic)."""
    final = data["final_relaxed_peak_deflection_m"]
    t_on, curve = record_curve(data["time"], final)
    out = {key: data.get(key) for key in ("t90_s", "t63_s", "instant_fraction", "viscous_tau_s")}
    if out["viscous_tau_s"] is None and out["instant_fraction"] is not None:
        t_after, fraction = curve
        out["viscous_tau_s"] = quantities.step_response_quadratic(
            [t_on + x for x in t_after], fraction, t_on, 0.0, 1.0)["viscous_tau_s"]
    out["response"] = curve
    return out


def result_time_errors(result: dict, truth: dict) -> dict:
    """time_errors of a transient result (result.json of any model) against reference_time's."""
    _, curve = record_curve(result["time"], result["final_relaxed_peak_deflection_m"])
    return time_errors(truth, result, curve)


def time_errors(truth: dict, values: dict, curve: tuple[list, list] | None) -> dict:
    """Errors of a step response (values: t90_s, instant_fraction, viscous_tau_s; curve: its
    response_curve, or None) against reference_time's: relative on the times, a difference on
    the instantaneous fraction, and the normalized response's largest distance at the reference's
    samples; None where either side lacks it. `t90_poorly_conditioned`: the truth's t90 is
    reported, not judged."""
    out = {}
    for key in ("t90_s", "viscous_tau_s"):
        ours, ref = values.get(key), truth.get(key)
        out[key] = None if ours is None or not ref else ours / ref - 1
    ours, ref = values.get("instant_fraction"), truth.get("instant_fraction")
    out["instant_fraction"] = None if ours is None or ref is None else ours - ref
    if curve is None:
        out["response_distance"] = None
    else:
        ref_t, ref_f = truth["response"]
        out["response_distance"] = quantities.response_distance(ref_f, quantities.response_at(ref_t, *curve))
    out["t90_poorly_conditioned"] = quantities.poorly_conditioned(truth.get("instant_fraction"))
    return out


LABELS = {"peak_deflection_m": "peak", "response_distance": "response", "instant_fraction": "instantaneous fraction",
          "viscous_tau_s": "viscous τ", "t90_s": "t90"}


def describe_error(quantity: str, error: float | None, limit: float | None, poor: bool = False) -> str:
    """The words of one error: a relative one in per cent, a difference of fractions as it is, the
    response distance as "within", with its tolerance, or "poorly conditioned: reported, not judged"."""
    label = LABELS[quantity]
    if error is None:
        text = f"{label} " + ("never reaches 90 %" if quantity == "t90_s" else "not measured")
    elif quantity == "response_distance":
        text = f"{label} within {error:.4f} of the reference's"
    elif quantity in DIFFERENCES:
        text = f"{label} {error:+.4f}"
    else:
        text = f"{label} {100 * error:+.2f} %"
    if poor:
        return text + " (poorly conditioned: reported, not judged)"
    if limit is None:
        return text
    return text + (f" (tolerance {limit:g})" if quantity in DIFFERENCES else f" (tolerance {100 * limit:g} %)")


def reference_values(scene_name: str, folder: Path | None = None) -> dict | None:
    """The committed full field's steady peak and time measures [SI] (reference_time's, under "time"),
    with their own relative uncertainty (the mesh study's and the time-step study's estimates), and
    under "missing" each of the two the reference does not hold, with the reason in words; None
    without a committed reference."""
    folder = reference_dir(folder)
    steady, transient = folder / f"{scene_name}.json", folder / f"{scene_name}-transient.json"
    if not steady.is_file():
        return None
    s = json.loads(steady.read_text())
    data, out = s["data"], {"missing": {}}
    if "peak_deflection_m" in data:
        out.update({"peak_deflection_m": data["peak_deflection_m"],
                    "peak_deflection_m_uncertainty": (s.get("study") or {}).get("estimated_error")})
    else:  # a limit-point record (contractile.results.write_limit): the full field stops before the scene's load
        out["missing"]["peak_deflection_m"] = (f"the full field meets a {data['kind']} at {data['critical_load']:.4g} "
                                               f"{data['critical_load_unit']}, before the scene's load: no steady peak")
    if transient.is_file():
        t = json.loads(transient.read_text())["data"]
        out["time"] = reference_time(t)
        out["t90_s"] = t["t90_s"]
        out["t90_s_uncertainty"] = ((t.get("time_study") or {}).get("t90_s") or {}).get("estimated_error")
    else:
        out["missing"]["t90_s"] = "no committed transient reference for this scene"
    return out


def compiled_errors(scene_name: str, rung: str, nodes: int, folder: Path | None = None, families: int = 1) -> dict | None:
    """Errors of the compiled rung (the FMU's code) against the reference: the steady peak's (relative)
    and, where the reference has a time protocol, time_errors'; under "missing" why the others are not
    measured (reference_values); None where the scene has no committed reference."""
    truth = reference_values(scene_name, folder)
    if truth is None:
        return None
    errors = {"missing": truth["missing"]}
    if "peak_deflection_m" not in truth and "time" not in truth:
        return errors
    scene = load_scene(scene_name, ["protocol.steady=false"])
    if rung == SHEET_RUNG:
        model = NativeSheet(scene, nodes, viscous=is_viscous(scene))
        model.steady()
        steady_peak = model.outputs()["peak_deflection"]
    else:
        model = NativeModel(scene, nodes=nodes, rung=rung, families=families)
        steady_peak = model.steady()["peak_deflection_m"]
    if "peak_deflection_m" in truth:
        errors["peak_deflection_m"] = steady_peak / truth["peak_deflection_m"] - 1
    if "time" in truth:
        run = model.step_response()
        _, curve = record_curve({"t_s": run["t_s"], "peak_deflection_m": run["peak_m"]},
                                run["metrics"]["final_relaxed_peak_deflection_m"])
        errors |= time_errors(truth["time"], run["metrics"], curve)
    return errors
