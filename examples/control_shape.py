"""Steer where the sheet peaks and how it tilts: the shape controller in your own loop.

    python examples/control_shape.py [PLANT.fmu]

circle-zones-a has two zones (x < 0 and x > 0), each with its matrix and fiber field: four inputs.
The controller (contractile.control.Controller) takes the measured shape, (peak height [mm], the
peak's position x along the centerline [mm], the slope dw/dx at the centre), and the reference
over its horizon, and returns the four fields. The plant here is the 2D sheet rung with its
viscous branch (at 8 rings, stepped in Python), or the sheet FMU if you give its path (contractile
fmu build --scene circle-zones-a), stepped by fmpy. The reference moves the peak to 40 % of the
centerline, then across the centre. The targets are checked against the reachable set first
(Controller.check: one recipe solve each, which would otherwise fall in the first step that sees
them). The first run computes the controller's map (a few minutes; cached after).
"""

import sys

import numpy as np

from contractile.control import Controller, Tuning
from contractile.control.sheet_plant import SheetFMUPlant, SheetPlant
from contractile.scene import load_scene

scene = load_scene("circle-zones-a", ["protocol.steady=false"])
h = 0.02
controller = Controller(scene, sample_s=h, tuning=Tuning(margin_min=3.5, move=10.0, effort=1.0, damping=10.0))
plant = SheetFMUPlant(sys.argv[1], scene, h) if len(sys.argv) > 1 else SheetPlant(scene, 8, h)
passive = plant.read().shape
targets = [(0.3, (2.8, -2.0, -0.17)), (1.3, (2.5, 1.2, 0.08))]  # (from time [s], (height mm, position mm, slope))
for recipe in controller.check([target for _, target in targets]):  # outside the reachable set: UnreachableTarget
    print(f"target {recipe.target.tolist()}: fields {np.round(recipe.fields_MV, 2).tolist()} MV/m at rest, "
          f"margin {recipe.margin:.2f}")


def reference(t):
    shape = passive
    for start, target in targets:
        shape = np.array(target) if t >= start else shape
    return shape


errors, references = [], []
measured = plant.read()
for k in range(int(2.3 / h)):
    t = k * h
    ahead = np.array([reference(t + (j + 1) * h) for j in range(controller.horizon)])
    fields = controller.step(measured.shape, ahead)        # the zones' (matrix, fiber) fields [MV/m]
    measured = plant.advance(fields)                       # the plant moves over the sample
    controller.prepare()                                   # while it moves
    references.append(reference(t + h))
    if t >= 1.7:
        errors.append(measured.shape - reference(t + h))
plant.close()
rms = np.sqrt(np.mean(np.square(errors), axis=0))
span = np.ptp(references, axis=0)
print(f"last fields: {np.round(fields, 2).tolist()} MV/m; plant margin {measured.pullin_margin:.2f}")
print(f"RMS error over the last 0.6 s: height {1e3 * rms[0]:.1f} um, position {1e3 * rms[1]:.1f} um, "
      f"slope {rms[2]:.4f}")
print(f"as fractions of the reference's span: {100 * rms[0] / span[0]:.2f} %, {100 * rms[1] / span[1]:.2f} %, "
      f"{100 * rms[2] / span[2]:.2f} %")
print(f"feedback median {1e3 * np.median(controller.feedback_s):.2f} ms, max {1e3 * np.max(controller.feedback_s):.2f} ms")
