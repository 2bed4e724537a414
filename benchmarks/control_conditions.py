"""The controller under the conditions of docs/control.md, on the shell FMU: figures and plots.

    python benchmarks/control_conditions.py [--no-record]

Each condition of contractile.control.demo.conditions (the demo's task; an unknown +20 % pressure
step; 10 um RMS of measurement noise; one sample of computation delay, planned for and not; the
margin floor approached, with and without the floor; the fully converged NMPC), run with the
membrane controller (8 elements, 20 ms) on the shell FMU (12 elements). Per condition it prints
the tracking RMS over the run and after the first second, the smallest margins and the fallbacks,
plots docs/control/condition_NAME.png, and writes the figures to docs/data/control_conditions.json
(benchmarks/record.py). tests/test_control_conditions.py checks the same runs.
"""

from __future__ import annotations

import argparse
import tempfile
import warnings

import numpy as np

from record import ROOT, write_record
from contractile.control import PlantLost, Tuning, demo

TITLES = {
    "nominal": "the demo's task",
    "pressure_step": "+20 % pressure at 2 s, unknown to the controller",
    "noise": "10 um RMS noise on the measured peak",
    "volume": "the pressure step, the volume measured too (its offset a fast walk)",
    "volume_slow_offset": "the pressure step, the volume measured too (its offset a slow walk)",
    "delay": "one sample of computation delay, planned for",
    "margin_floor": "a reference beyond reach, the model's margin kept above 10",
    "margin_free": "the same without the floor",
    "margin_floor_low": "floor 5, matrix field to 12 MV/m",
    "converged": "the SQP iterated to convergence every sample",
}


def own_model(scene, on_fmu) -> dict:
    """The same controller and reference on its own model (ModelPlant) against the FMU's run: the mismatch
    the feedback corrects (tests/test_control.py pins it)."""
    on_model = demo.track(scene, None, "membrane", 8, passive_mm=on_fmu.reference_mm[0])
    late = on_fmu.t_s >= 1.0
    peak_gap = np.abs(on_fmu.peak_mm - on_model.peak_mm)[late]
    field_gap = (on_fmu.fields_MV - on_model.fields_MV)[late]
    return {"own_rms_after_1s_mm": on_model.rms_error_mm(1.0), "peak_gap_rms_mm": float(np.sqrt(np.mean(peak_gap**2))),
            "peak_gap_max_mm": float(peak_gap.max()), "field_gap_rms_MV": np.sqrt(np.mean(field_gap**2, axis=0)).tolist(),
            "field_gap_mean_MV": field_gap.mean(axis=0).tolist()}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-record", action="store_true")
    args = parser.parse_args(argv)
    scene = demo.demo_scene()
    figures = {}
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fmu = demo.build_plant_fmu(scene, tmp)
        results = {}
        for name, (tuning, _, _) in demo.conditions(scene).items():
            try:
                result = demo.run_condition(scene, fmu, name)
            except PlantLost as lost:
                figures[name] = {"lost": str(lost)}
                print(f"{name:16s} lost the plant: {lost}")
                continue
            except Exception as failed:  # fmpy raises on the FMU's error status: the plant itself failed
                figures[name] = {"plant_failed": str(failed)}
                print(f"{name:16s} the plant failed: {failed}")
                continue
            results[name] = result
            s = result.summary()
            figures[name] = {k: s[k] for k in ("rms_error_mm", "rms_error_after_1s_mm", "rms_error_of_span",
                                                "rms_error_after_1s_of_span", "reference_span_mm", "min_margin",
                                                "min_model_margin", "min_stress_kPa", "fallbacks", "samples")}
            figures[name]["final_matrix_field_MV"] = float(result.fields_MV[-1, 0])
            figures[name]["estimated_pressure_min_Pa"] = float(result.estimated_pressure_Pa.min())
            figures[name]["estimated_pressure_max_Pa"] = float(result.estimated_pressure_Pa.max())
            print(f"{name:16s} RMS {1e3 * s['rms_error_mm']:6.2f} um = {100 * s['rms_error_of_span']:.2f} % of span "
                  f"({100 * s['rms_error_after_1s_of_span']:.2f} % after 1 s)  margin: FMU >= {s['min_margin']:.2f}, "
                  f"model >= {s['min_model_margin']:.2f}  fallbacks {s['fallbacks']}")
            demo.plot(result, ROOT / "docs" / "control" / f"condition_{name}.png",
                      f"{TITLES[name]}: RMS {100 * s['rms_error_of_span']:.2f} % of span", tuning.margin_min)
        figures["own_model"] = own_model(scene, results["nominal"])
        taut = demo.track(scene, fmu, "membrane", 8, Tuning(no_wrinkling=True))
    for name in ("pressure_step", "volume", "volume_slow_offset"):
        figures[name].update(demo.disturbance_figures(results[name]))
    noisy, clean = results["noise"], results["nominal"]
    figures["noise"]["added_by_noise_mm"] = float(np.sqrt(noisy.rms_error_mm() ** 2 - clean.rms_error_mm() ** 2))
    rti, converged = results["nominal"], results["converged"]
    figures["converged"]["rti_minus_converged_rms_mm"] = rti.rms_error_mm() - converged.rms_error_mm()
    figures["converged"]["peak_difference_rms_mm"] = float(np.sqrt(np.mean((rti.peak_mm - converged.peak_mm) ** 2)))
    figures["no_wrinkling"] = {"min_stress_kPa": taut.summary()["min_stress_kPa"],
                               "free_min_stress_kPa": clean.summary()["min_stress_kPa"],
                               "rms_error_of_span": taut.summary()["rms_error_of_span"]}
    e = np.abs(clean.peak_mm - clean.reference_mm)
    step_samples = np.isin(np.round(clean.t_s, 6), [time for time, _ in demo.STEPS])
    figures["nominal"]["worst_error_mm"] = float(e.max())
    figures["nominal"]["rms_error_without_step_samples_mm"] = float(np.sqrt(np.mean(e[~step_samples] ** 2)))
    print(f"pressure step: worst {100 * figures['pressure_step']['worst_after_step_of_span']:.1f} % of span, "
          f"{100 * figures['pressure_step']['worst_after_settle_of_span']:.2f} % from 0.5 s after; noise adds "
          f"{1e3 * figures['noise']['added_by_noise_mm']:.1f} um; RTI - converged RMS "
          f"{1e3 * figures['converged']['rti_minus_converged_rms_mm']:.3f} um")
    if not args.no_record:
        print(f"wrote {write_record('control_conditions', figures)}")
    return figures


if __name__ == "__main__":
    main()
