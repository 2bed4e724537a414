"""Where the committed full-field reference dataset is found.

The dataset (the repository's `reference/`: `fullfield/` with one JSON per scene
and protocol and `manifest.json`, `fullfield-3d/` with the bridge to the 3D solid)
ships inside the package as `contractile.reference_data`, so an installed copy
finds it from any folder. A user's own dataset, for example one written by
`contractile reference build --out DIR`, is named by `--reference DIR` or by the
environment variable CONTRACTILE_REFERENCE; either names the `fullfield` folder.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

ENVIRONMENT_VARIABLE = "CONTRACTILE_REFERENCE"


class ReferenceNotFound(ValueError):
    """A reference folder that was named but does not hold a dataset."""


def reference_dir(explicit: str | Path | None = None) -> Path:
    """The folder of the full-field reference files: `explicit`, else $CONTRACTILE_REFERENCE,
    else the dataset shipped in the package. A named folder without manifest.json is refused."""
    named = explicit or os.environ.get(ENVIRONMENT_VARIABLE)
    if named:
        path = Path(named)
        if not (path / "manifest.json").is_file():
            source = "--reference" if explicit else ENVIRONMENT_VARIABLE
            raise ReferenceNotFound(f"{source} names {path}, which holds no reference dataset (no manifest.json)")
        return path
    return Path(str(resources.files("contractile.reference_data"))) / "fullfield"


def bridge_dir(fullfield_dir: Path) -> Path:
    """The folder of the 3D-solid bridge files that goes with a reference folder."""
    return Path(fullfield_dir).parent / "fullfield-3d"
