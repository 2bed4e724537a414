"""One misuse of an FMU, run in its own process by tests/test_fmu.py.

    python tests/fmu_misuse.py FILE.fmu VERSION CASE

Prints what the FMU logged, `REFUSED <exception>` when a call was refused,
and `SURVIVED` when the process got to the end with the instance freed: a
crash of the FMU shows as a missing `SURVIVED` and a non-zero exit status.
"""

from __future__ import annotations

import math
import os
import sys

from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from contractile.fmu.host import open_fmu

VR = {"pressure": 1, "matrix_field": 2, "fiber_field": 3, "peak_deflection": 11, "pullin_margin": 16, "mu": 21,
      "thickness": 28}


class Session:
    """The same few calls for FMI 2 and FMI 3 slaves."""

    def __init__(self, path: str, version: int, guid_override: str | None = None):
        self.opened = open_fmu(path, instance="misuse", instantiate=False)  # its folder removed when main ends
        self.md, self.version, self.fmu = self.opened.description, version, self.opened.slave
        if guid_override:  # the raw API on purpose: another model's token, which the FMU must refuse
            cls = FMU2Slave if version == 2 else FMU3Slave
            self.fmu = cls(guid=guid_override, unzipDirectory=self.opened.unpacked,
                           modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="misuse")

    def instantiate(self):
        self.fmu.instantiate(loggingOn=True)

    def enter(self, tolerance=None):
        if self.version == 2:
            self.fmu.setupExperiment(tolerance=tolerance, startTime=0.0)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(tolerance=tolerance, startTime=0.0)

    def init(self):
        self.enter()
        self.fmu.exitInitializationMode()

    def get(self, vrs):
        return self.fmu.getReal(vrs) if self.version == 2 else self.fmu.getFloat64(vrs)

    def set(self, vrs, values):
        return self.fmu.setReal(vrs, values) if self.version == 2 else self.fmu.setFloat64(vrs, values)

    def step(self, t, h):
        return self.fmu.doStep(t, h)


def run(case: str, s: Session) -> None:
    if case == "wrong_guid":
        s.instantiate()  # raises: the FMU returns NULL
        return
    s.instantiate()
    cases = {
        "unknown_vr": lambda: (s.init(), s.get([999])),
        "nan_input": lambda: (s.init(), s.set([VR["pressure"]], [math.nan])),
        "inf_field": lambda: (s.init(), s.set([VR["fiber_field"]], [math.inf])),
        "zero_pressure": lambda: (s.init(), s.set([VR["pressure"]], [0.0])),
        "negative_field": lambda: (s.init(), s.set([VR["matrix_field"]], [-1e6])),
        "field_beyond_breakdown": lambda: (s.init(), s.set([VR["fiber_field"]], [2e10])),
        "negative_step": lambda: (s.init(), s.step(0.0, -1e-3)),
        "zero_step": lambda: (s.init(), s.step(0.0, 0.0)),
        "step_before_init": lambda: s.step(0.0, 1e-3),
        "wrong_time": lambda: (s.init(), s.step(0.5, 1e-3)),
        "parameter_range": lambda: s.set([VR["mu"]], [-1.0]),
        "parameter_after_init": lambda: (s.init(), s.set([VR["thickness"]], [1e-3])),
        "bad_tolerance": lambda: s.enter(tolerance=-1.0),
        "set_output": lambda: (s.init(), s.set([VR["peak_deflection"]], [1.0])),
        "pullin_at_start": lambda: s.init(),
        "pullin_while_running": lambda: _pullin_while_running(s),
        "garbage_state": lambda: _garbage_state(s),
        # out of phase: refused by component.c's table of the calls each phase allows
        "enter_twice": lambda: (s.init(), s.enter()),
        "exit_before_enter": lambda: s.fmu.exitInitializationMode(),
        "input_after_terminate": lambda: (s.init(), s.fmu.terminate(), s.set([VR["pressure"]], [100.0])),
    }
    try:
        cases[case]()
    finally:
        if s.version == 2:
            s.fmu.fmi2FreeInstance(s.fmu.component)
        else:
            s.fmu.fmi3FreeInstance(s.fmu.component)


def _pullin_while_running(s: Session) -> None:
    s.set([VR["matrix_field"]], [5e6])
    s.init()
    for k in range(10):
        s.step(k * 1e-3, 1e-3)
    print("margin at 5 MV/m", s.get([VR["pullin_margin"]])[0])
    s.set([VR["matrix_field"]], [10e6])
    s.step(10e-3, 1e-3)


def _garbage_state(s: Session) -> None:
    s.init()
    size = len(s.fmu.serializeFMUstate(s.fmu.getFMUstate())) if s.version == 2 else \
        len(s.fmu.serializeFMUState(s.fmu.getFMUState()))
    junk = os.urandom(size)
    if s.version == 2:
        s.fmu.deSerializeFMUstate(junk)
    else:
        s.fmu.deserializeFMUState(junk)


def main() -> int:
    path, version, case = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    session = Session(path, version, guid_override="{wrong}" if case == "wrong_guid" else None)
    try:
        run(case, session)
        print("ACCEPTED")
    except FMICallException as refused:
        print(f"REFUSED {refused}")
    except Exception as refused:  # fmpy raises a plain Exception when instantiation returns NULL
        print(f"REFUSED {refused}")
    sys.stdout.flush()
    print("SURVIVED")
    session.opened.close(free=False)  # the folder only: a misused instance is not freed here
    return 0


if __name__ == "__main__":
    sys.exit(main())
