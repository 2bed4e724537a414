"""One FMU opened as a host opens it: unpacked, its description read, an fmpy slave instantiated.

The tests, the benchmarks and the control plants drive our FMUs through fmpy's low-level
slaves (FMU2Slave, FMU3Slave) to step them as a host does; this is the one place that sets
one up. fmpy is imported here, when an FMU is opened, not when contractile.fmu is.

The folder an FMU is unpacked to is a tempfile.TemporaryDirectory that OpenedFMU holds: close()
(or leaving `with open_fmu(...) as opened:`) frees the instance and removes it, and a failed
open removes it before it raises, so that a run leaves the system's temporary folder as it found it.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class OpenedFMU:
    """An fmpy slave, the model description and the folder it was unpacked to; keep it (not only its
    slave) while the slave runs: the folder open_fmu made goes with it."""

    slave: object
    description: object
    unpacked: str
    folder: tempfile.TemporaryDirectory | None = field(default=None, repr=False)  # None: the caller's folder

    def close(self, free: bool = True) -> None:
        """Free the instance (or, never instantiated, unload its library) unless `free` is False (the
        caller freed it), then remove the folder open_fmu unpacked to, even if freeing raised."""
        try:
            if free and getattr(self.slave, "component", None) is not None:
                self.slave.freeInstance()  # fmpy's: fmi2FreeInstance/fmi3FreeInstance, then the library unloaded
            elif free:
                self.slave.freeLibrary()
        finally:
            if self.folder is not None:
                self.folder.cleanup()

    def __enter__(self) -> OpenedFMU:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_fmu(path: str | Path, interface: str = "CoSimulation", instance: str = "contractile",
             unpacked: str | None = None, instantiate: bool = True, logging: bool = False) -> OpenedFMU:
    """Unpack `path` into a temporary folder (or use `unpacked`, left in place), read its description
    and make a slave of its FMI version for `interface` ("CoSimulation" or "ModelExchange"),
    instantiated unless `instantiate` is False (a test of instantiation itself); `logging`: the FMU's
    log on (fmpy prints it to stdout). ValueError names an interface the FMU lacks."""
    from fmpy import extract, read_model_description

    description = read_model_description(str(path))
    version = int(description.fmiVersion.split(".")[0])
    kind = description.coSimulation if interface == "CoSimulation" else description.modelExchange
    if kind is None:
        raise ValueError(f"{path} has no {interface} interface")
    folder = None if unpacked else tempfile.TemporaryDirectory(prefix="contractile_fmu_", ignore_cleanup_errors=True)
    here = os.getcwd()
    try:
        if folder is not None:
            unpacked = extract(str(path), folder.name)
        common = dict(unzipDirectory=unpacked, modelIdentifier=kind.modelIdentifier, instanceName=instance)
        if version == 2:
            from fmpy.fmi2 import FMU2Model, FMU2Slave

            slave = (FMU2Slave if interface == "CoSimulation" else FMU2Model)(guid=description.guid, **common)
        else:
            from fmpy.fmi3 import FMU3Model, FMU3Slave

            slave = (FMU3Slave if interface == "CoSimulation" else FMU3Model)(guid=description.instantiationToken,
                                                                              **common)
        opened = OpenedFMU(slave, description, unpacked, folder)
    except BaseException:
        os.chdir(here)  # fmpy changes into binaries/<platform> to load the library and, if that fails, stays there
        if folder is not None:
            folder.cleanup()
        raise
    if instantiate:
        try:
            slave.instantiate(loggingOn=logging)
        except BaseException:
            opened.close()
            raise
    return opened
