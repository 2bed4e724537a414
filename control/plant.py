"""The plants a controller drives, one sample at a time: set the fields, advance h, read the outputs.

FMUPlant: a Co-Simulation FMU (contractile fmu build) stepped by fmpy, instantiated once
and doStep'ed in a loop as a host does (tests/test_fmu_loop.py). ModelPlant: the
controller's own sampled model, for the model-against-plant comparison.
Both return a Measurement in SI units as the FMU gives them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from contractile.control.model import MV, SampledModel, sampled
from contractile.fmu.host import open_fmu
from contractile.fmu.interface import VR_INPUT, VR_OUTPUT

OUTPUTS = 6  # peak, volume, twist, thickness stretch, smallest principal stress, pull-in margin (fmu/interface.py)


@dataclass
class Measurement:
    peak_m: float
    volume_m3: float
    min_principal_stress_Pa: float
    pullin_margin: float


def close_fmu(fmu, opened) -> None:
    """Terminate and free an FMU plant's instance and remove its unpacked folder; after a failed doStep
    the FMU refuses terminate, which must not hide that failure."""
    try:
        fmu.terminate()
    except Exception:  # fmpy raises on the error status of a failed instance
        pass
    opened.close()


class FMUPlant:
    """An FMU (FMI 2, Co-Simulation) at the scene's relaxed passive state, stepped every h [s]."""

    def __init__(self, path, pressure_Pa: float, h: float):
        self._opened = open_fmu(path, "CoSimulation", instance="plant")
        self.fmu, self.description = self._opened.slave, self._opened.description  # fmpy's slave, the FMU's variables
        self.h, self.time = h, 0.0
        self.pressure = pressure_Pa
        try:
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.setReal([VR_INPUT, VR_INPUT + 1, VR_INPUT + 2], [pressure_Pa, 0.0, 0.0])
            self.fmu.enterInitializationMode()
            self.fmu.exitInitializationMode()
        except BaseException:  # a refused start: the instance freed and its unpacked folder removed
            self._opened.close()
            raise

    def read(self) -> Measurement:
        y = self.fmu.getReal(list(range(VR_OUTPUT, VR_OUTPUT + OUTPUTS)))
        return Measurement(y[0], y[1], y[4], y[5])

    def advance(self, fields_MV, pressure_Pa: float | None = None) -> Measurement:
        """One sample under the fields [MV/m] and the pressure (default the plant's own) held."""
        pressure = self.pressure if pressure_Pa is None else pressure_Pa
        self.fmu.setReal([VR_INPUT, VR_INPUT + 1, VR_INPUT + 2], [pressure, *(MV * np.asarray(fields_MV))])
        self.fmu.doStep(self.time, self.h)  # fmpy raises on an error status
        self.time += self.h
        return self.read()

    def close(self):
        close_fmu(self.fmu, self._opened)

    def __enter__(self) -> FMUPlant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class ModelPlant:
    """The sampled model itself as the plant, `substeps` backward-Euler steps per sample."""

    def __init__(self, model: SampledModel, pressure_Pa: float, substeps: int = 4):
        self.fine = sampled(model.scene, model.model.rung_name, model.model.layout.nodes, model.h / substeps)
        self.substeps, self.pressure = substeps, pressure_Pa
        self.x, self.zeta = self.fine.relaxed_passive()
        self.fields, self.now = np.zeros(2), pressure_Pa

    def read(self) -> Measurement:
        y = self.fine.model.outputs(self.x, self.zeta * self.fine.z_scale,
                                    np.concatenate([[self.now], MV * self.fields])).full().ravel()
        margin, _ = self.fine.margin(self.x, self.zeta, self.fields, self.now)
        return Measurement(y[0], y[1], y[4], margin)

    def advance(self, fields_MV, pressure_Pa: float | None = None) -> Measurement:
        before, self.fields = self.fields, np.asarray(fields_MV, dtype=float)
        self.now = self.pressure if pressure_Pa is None else pressure_Pa
        for _ in range(self.substeps):
            self.x, self.zeta = self.fine.step(self.x, self.zeta, self.fields, self.now, before)
            before = self.fields
        return self.read()

    def close(self):
        pass

