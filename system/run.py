"""One `contractile system run`: the engine's time series as CSV with units, and the plot."""

from __future__ import annotations

import csv
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from contractile.results import write_file_atomic
from contractile.system import engine

UNITS = {"t_s": "s", "pressure": "Pa", "source_pressure": "Pa", "valve_opening": "1", "volume": "m3",
         "peak_deflection": "m"}


def _unit(key: str) -> str:
    return UNITS["t_s"] if key == "t_s" else UNITS[key.split(".")[-1]]


def check_domain(result: dict, ssp_path) -> None:
    """ecos steps on when an FMU refuses an input: a pressure below the membranes' lowest is the
    exchange diverging, reported here instead of written as a result."""
    from fmpy import read_model_description

    system = engine.read_system(ssp_path)

    with tempfile.TemporaryDirectory() as tmp, zipfile.ZipFile(ssp_path) as archive:
        for m in system.membranes:
            archive.extract(system.components[m], tmp)
            md = read_model_description(str(Path(tmp, system.components[m])))
            low = next(v.min for v in md.modelVariables if v.name == "pressure")
            if low is None:
                continue
            bad = np.nonzero(result["supply.pressure"] < float(low))[0]
            if len(bad):
                raise engine.CouplingFailed(
                    f"the exchange diverged: the chamber's pressure reached {result['supply.pressure'][bad[0]]:.4g} Pa "
                    f"at t = {result['t_s'][bad[0]]:.4g} s, below what membrane {m} takes ({float(low):g} Pa); the "
                    "engine stepped on past the FMU's refusal, so no result is written")


def write_csv(result: dict, path) -> Path:
    """One column per series, its unit in the header (name [unit]); written atomically."""
    path = Path(path)
    keys = [k for k in result if k != "iterations"]

    def write(tmp):
        with open(tmp, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow([f"{k} [{_unit(k)}]" for k in keys])
            for row in zip(*(result[k] for k in keys)):
                writer.writerow([repr(float(v)) for v in row])
    return write_file_atomic(path, write)


def plot(result: dict, path, reference: dict | None = None) -> Path:
    """Pressure, volume and peak against time (the monolithic solve dashed, when given)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    membranes = sorted({k.split(".")[0] for k in result if k.endswith(".volume")})
    fig, axes = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True)
    t = result["t_s"]
    axes[0].plot(t, result["supply.pressure"], label="chamber")
    axes[0].plot(t, result["supply.source_pressure"], ":", label="source")
    if reference is not None:
        axes[0].plot(reference["t_s"], reference["pressure_Pa"], "k--", lw=0.8, label="monolithic")
    for m in membranes:
        axes[1].plot(t, result[f"{m}.volume"] * 1e9, label=m)
        axes[2].plot(t, result[f"{m}.peak_deflection"] * 1e3, label=m)
        if reference is not None:
            axes[1].plot(reference["t_s"], reference[f"{m}.volume_m3"] * 1e9, "k--", lw=0.8)
            axes[2].plot(reference["t_s"], reference[f"{m}.peak_m"] * 1e3, "k--", lw=0.8)
    axes[0].set_ylabel("pressure [Pa]")
    axes[1].set_ylabel("volume [mm³]")
    axes[2].set_ylabel("peak [mm]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run(ssp_path, step: float, until: float, out_dir, coupling: str = "ecos", warn=None) -> dict:
    """Run the SSP (coupling: ecos, or our fmpy master's jacobi, gauss-seidel or iterated), check the domain,
    write out_dir/system.csv and system.png; returns the result, the estimate and the warning (or None),
    which goes to `warn` before the run starts."""
    if not zipfile.is_zipfile(ssp_path):
        raise ValueError(f"{ssp_path} is not an SSP: no such file, or not the zip archive `contractile system build` "
                         "writes (build one from a SPEC.toml first)")
    if not (step > 0 and until > 0 and until >= step):
        raise ValueError(f"--step and --until must be > 0 with until >= step, got {step}, {until}")
    estimated = engine.estimate(ssp_path)
    scheme = "jacobi" if coupling in ("ecos", "jacobi") else coupling
    warning = engine.warning(estimated, step, scheme) if scheme in ("jacobi", "gauss-seidel") else None
    if warning and warn is not None:
        warn(warning)
    if coupling == "ecos":
        result = engine.run_ecos(ssp_path, step, until)
    else:
        result = engine.run_fmpy(ssp_path, step, until, coupling)
    check_domain(result, ssp_path)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path = write_csv(result, out_dir / "system.csv")
    png = plot(result, out_dir / "system.png")
    return {"result": result, "estimate": estimated, "warning": warning, "csv": csv_path, "plot": png}
