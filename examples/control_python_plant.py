"""Drive contractile's controller from your own loop, on a plant that is a plain Python function.

The plant here is a lumped stand-in for a real actuator (not contractile's model): the peak moves
towards a quadratic map of the fields, 70 % at once and 30 % with a 0.25 s lag, and its pressure
rises by 10 Pa at 2 s without telling the controller. The controller sees only the peak.

    python examples/control_python_plant.py
"""

import numpy as np

from contractile.control import Controller, Tuning
from contractile.scene import load_scene

H = 0.02  # sample time [s]


class LumpedPlant:
    """peak = y0(p) + 0.011 E_m² − 0.006 E_f² [mm, MV/m] at rest; a slow share relaxing with tau."""

    def __init__(self, tau_s=0.25, slow=0.3):
        self.tau, self.slow, self.lag, self.t = tau_s, slow, 0.0, 0.0

    def rest_peak(self, fields, pressure_Pa):
        return 2.24 * (pressure_Pa / 100.0) ** (1 / 3) + 0.011 * fields[0] ** 2 - 0.006 * fields[1] ** 2

    def __call__(self, fields) -> float:
        """Hold `fields` [MV/m] for one sample; the peak [mm] at its end."""
        pressure = 110.0 if self.t >= 2.0 else 100.0
        target = self.rest_peak(fields, pressure) - self.rest_peak((0, 0), pressure)
        self.lag += (1 - np.exp(-H / self.tau)) * (target - self.lag)
        self.t += H
        return self.rest_peak((0, 0), pressure) + (1 - self.slow) * target + self.slow * self.lag


def reference(t):
    return 2.24 + (0.3 if 0.5 <= t < 2.5 else 0.0) - (0.2 if t >= 3.0 else 0.0)


scene = load_scene("circle-radial-fiber12", ["load.field_mode=nominal", "protocol.steady=false"])
controller = Controller(scene, rung="membrane", nodes=8, sample_s=H, tuning=Tuning())
plant = LumpedPlant()
peak, errors = plant((0.0, 0.0)), []
for k in range(200):  # 4 s
    t = k * H
    ahead = [reference(t + (j + 1) * H) for j in range(controller.horizon)]  # the reference previewed
    fields = controller.step(peak, ahead)  # measurement in, fields out
    peak = plant(fields)                   # the plant moves over the sample
    controller.prepare()                   # the controller prepares the next sample meanwhile
    errors.append(peak - reference(t + H))
    if k % 25 == 0:
        print(f"t = {t + H:4.2f} s  peak {peak:.3f} mm  reference {reference(t + H):.3f} mm  fields "
              f"{fields[0]:5.2f} {fields[1]:5.2f} MV/m  estimated pressure {controller.estimated_pressure_Pa:6.1f} Pa")
late = np.asarray(errors[50:])
print(f"RMS error after 1 s: {1e3 * np.sqrt(np.mean(late**2)):.1f} um; feedback median "
      f"{1e3 * np.median(controller.feedback_s):.2f} ms, max {1e3 * np.max(controller.feedback_s):.2f} ms")
