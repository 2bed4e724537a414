"""The compiled reduced model's errors against the full-field reference: the FMU's numbers.

`contractile.reduced.native` runs the C code and the integrator that the FMU carries, so its
steady peak and step response are the FMU's. One function for the default FMU's accuracy,
used by `contractile fmu build`, `contractile report`, the tests and benchmarks/fmu.py.
"""

from __future__ import annotations

import json
from pathlib import Path

from contractile.reduced.native import NativeModel
from contractile.reference import reference_dir
from contractile.scene import load_scene


def reference_values(scene_name: str, folder: Path | None = None) -> dict | None:
    """The committed full field's steady peak and t90 [SI], with their own relative uncertainty
    (the mesh study's and the time-step study's estimates), and under "missing" each of the two the
    reference does not hold, with the reason in words; None without a committed reference."""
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
        out["t90_s"] = t["t90_s"]
        out["t90_s_uncertainty"] = ((t.get("time_study") or {}).get("t90_s") or {}).get("estimated_error")
    else:
        out["missing"]["t90_s"] = "no committed transient reference for this scene"
    return out


def compiled_errors(scene_name: str, rung: str, nodes: int, folder: Path | None = None) -> dict | None:
    """Relative errors of the compiled rung (the FMU's code) on the steady peak and t90 against the
    reference, for those it holds, and under "missing" why the others are not measured (reference_values);
    None where the scene has no committed reference."""
    truth = reference_values(scene_name, folder)
    if truth is None:
        return None
    errors = {"missing": truth["missing"]}
    if "peak_deflection_m" not in truth and "t90_s" not in truth:
        return errors
    model = NativeModel(load_scene(scene_name, ["protocol.steady=false"]), nodes=nodes, rung=rung)
    if "peak_deflection_m" in truth:
        errors["peak_deflection_m"] = model.steady()["peak_deflection_m"] / truth["peak_deflection_m"] - 1
    if "t90_s" in truth:
        t90 = model.step_response()["metrics"]["t90_s"]
        errors["t90_s"] = None if not t90 else t90 / truth["t90_s"] - 1
    return errors
