"""Drive contractile's controller from your own loop, with an FMU stepped by fmpy as the plant.

The plant is the shell FMU of the demo scene (`contractile fmu build`, 12 elements); the controller
is the membrane rung. Only the FMU's peak_deflection goes to the controller; its pull-in margin is
printed beside the controller's own, to compare.

    python examples/control_fmu_fmpy.py [PLANT.fmu]     # without a path it builds the FMU (about 20 s)
"""

import sys
import tempfile
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from contractile.control import Controller, Tuning
from contractile.scene import load_scene

H, PRESSURE = 0.02, 100.0
scene = load_scene("circle-radial-fiber12", ["load.field_mode=nominal", "protocol.steady=false"])

with tempfile.TemporaryDirectory() as tmp:
    if len(sys.argv) > 1:
        path = Path(sys.argv[1])
    else:
        from contractile.fmu.build import build

        path = build(scene, Path(tmp) / "plant.fmu", 2, 12, "shell")
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), tmp + "/unzipped"),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="plant")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.setReal([vr["pressure"], vr["matrix_field"], vr["fiber_field"]], [PRESSURE, 0.0, 0.0])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()

    controller = Controller(scene, rung="membrane", nodes=8, sample_s=H, tuning=Tuning())
    passive = 1e3 * fmu.getReal([vr["peak_deflection"]])[0]

    def reference(t):
        return passive + 0.3 * (t >= 0.5) - 0.5 * (t >= 1.5)

    errors = []
    for k in range(125):  # 2.5 s
        t = k * H
        peak_mm = 1e3 * fmu.getReal([vr["peak_deflection"]])[0]  # the measurement
        fields = controller.step(peak_mm, [reference(t + (j + 1) * H) for j in range(controller.horizon)])
        fmu.setReal([vr["matrix_field"], vr["fiber_field"]], list(1e6 * fields))  # MV/m to V/m
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=H)
        controller.prepare()
        errors.append(1e3 * fmu.getReal([vr["peak_deflection"]])[0] - reference(t + H))
        if k % 25 == 0:
            print(f"t = {t + H:4.2f} s  error {1e3 * errors[-1]:7.2f} um  fields {fields[0]:5.2f} {fields[1]:5.2f} "
                  f"MV/m  pull-in margin: FMU {fmu.getReal([vr['pullin_margin']])[0]:.2f}, controller's model "
                  f"{controller.model_margin:.2f}")
    fmu.terminate()
    fmu.freeInstance()
late = np.asarray(errors[50:])
print(f"RMS error after 1 s: {1e3 * np.sqrt(np.mean(late**2)):.1f} um; feedback median "
      f"{1e3 * np.median(controller.feedback_s):.2f} ms, max {1e3 * np.max(controller.feedback_s):.2f} ms")
