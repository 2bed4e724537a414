"""One FMU opened as a host opens it: unpacked, its description read, an fmpy slave instantiated.

The tests, the benchmarks and the control plants drive our FMUs through fmpy's low-level
slaves (FMU2Slave, FMU3Slave) to step them as a host does; this is the one place that sets
one up. fmpy is imported here, when an FMU is opened, not when contractile.fmu is.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path


@dataclass
class OpenedFMU:
    """An instantiated slave, the model description and the folder it was unpacked to."""

    slave: object
    description: object
    unpacked: str

    def close(self, remove: bool = True) -> None:
        """Free the instance and, with `remove`, the unpacked folder."""
        self.slave.freeInstance()
        if remove:
            shutil.rmtree(self.unpacked, ignore_errors=True)


def open_fmu(path: str | Path, interface: str = "CoSimulation", instance: str = "contractile",
             unpacked: str | None = None, instantiate: bool = True, logging: bool = False) -> OpenedFMU:
    """Unpack `path` (or use `unpacked`), read its description and make a slave of its FMI version
    for `interface` ("CoSimulation" or "ModelExchange"), instantiated unless `instantiate` is False
    (a test of instantiation itself); `logging`: the FMU's log on (fmpy prints it to stdout).
    ValueError names an interface the FMU lacks."""
    from fmpy import extract, read_model_description

    description = read_model_description(str(path))
    version = int(description.fmiVersion.split(".")[0])
    kind = description.coSimulation if interface == "CoSimulation" else description.modelExchange
    if kind is None:
        raise ValueError(f"{path} has no {interface} interface")
    folder = unpacked or extract(str(path))
    common = dict(unzipDirectory=folder, modelIdentifier=kind.modelIdentifier, instanceName=instance)
    if version == 2:
        from fmpy.fmi2 import FMU2Model, FMU2Slave

        slave = (FMU2Slave if interface == "CoSimulation" else FMU2Model)(guid=description.guid, **common)
    else:
        from fmpy.fmi3 import FMU3Model, FMU3Slave

        slave = (FMU3Slave if interface == "CoSimulation" else FMU3Model)(guid=description.instantiationToken, **common)
    if instantiate:
        slave.instantiate(loggingOn=logging)
    return OpenedFMU(slave, description, folder)
