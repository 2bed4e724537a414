"""Drive contractile's controller from your own loop, with an FMU stepped by fmpy as the plant.

The plant is the shell FMU of the demo scene (`contractile fmu build`, 12 elements), opened by fmpy
as a Co-Simulation slave and stepped one doStep a sample (contractile.control.plant.FMUPlant, the
plant of `contractile control demo`); the controller is the membrane rung. Only the FMU's peak_deflection goes to the controller; its pull-in margin is
printed beside the controller's own, to compare.

    python examples/control_fmu_fmpy.py [PLANT.fmu]     # without a path it builds the FMU (about 20 s)
"""

import sys
import tempfile
from pathlib import Path

import numpy as np

from contractile.control import Controller, Tuning
from contractile.control.plant import FMUPlant
from contractile.scene import load_scene

H, PRESSURE = 0.02, 100.0
scene = load_scene("circle-radial-fiber12", ["load.field_mode=nominal", "protocol.steady=false"])

with tempfile.TemporaryDirectory() as tmp:
    if len(sys.argv) > 1:
        path = Path(sys.argv[1])
    else:
        from contractile.fmu.build import build

        path = build(scene, Path(tmp) / "plant.fmu", 2, 12, "shell")
    with FMUPlant(path, PRESSURE, H) as plant:  # relaxed passive under the pressure, fields off
        controller = Controller(scene, rung="membrane", nodes=8, sample_s=H, tuning=Tuning())
        passive = 1e3 * plant.read().peak_m

        def reference(t):
            return passive + 0.3 * (t >= 0.5) - 0.5 * (t >= 1.5)

        errors = []
        for k in range(125):  # 2.5 s
            t = k * H
            peak_mm = 1e3 * plant.read().peak_m  # the measurement
            fields = controller.step(peak_mm, [reference(t + (j + 1) * H) for j in range(controller.horizon)])
            measured = plant.advance(fields)  # the fields [MV/m] held over one doStep of H
            controller.prepare()
            errors.append(1e3 * measured.peak_m - reference(t + H))
            if k % 25 == 0:
                print(f"t = {t + H:4.2f} s  error {1e3 * errors[-1]:7.2f} um  fields {fields[0]:5.2f} {fields[1]:5.2f} "
                      f"MV/m  pull-in margin: FMU {measured.pullin_margin:.2f}, controller's model "
                      f"{controller.model_margin:.2f}")
late = np.asarray(errors[50:])
print(f"RMS error after 1 s: {1e3 * np.sqrt(np.mean(late**2)):.1f} um; feedback median "
      f"{1e3 * np.median(controller.feedback_s):.2f} ms, max {1e3 * np.max(controller.feedback_s):.2f} ms")
