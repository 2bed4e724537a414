"""The committed full-field reference dataset, installed as `contractile.reference_data`.

Data only: `fullfield/*.json` (one file per scene and protocol, and manifest.json)
and `fullfield-3d/*.json`. `contractile.reference.reference_dir()` finds it;
`contractile reference build` writes a new one (docs/fullfield.md).
"""
