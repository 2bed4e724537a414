"""Scene catalog, TOML round trip, overrides and the errors bad scenes get."""

import copy

import pytest

from contractile.scene import (
    DEFAULT_SCENE,
    SceneError,
    apply_overrides,
    catalog_names,
    load_scene,
    read_raw,
    scene_from_dict,
)

MODEL_MD_CATALOG = (
    ["circle-passive", "circle-fiber12", "circle-matrix10", "circle-zones-a", "circle-zones-b", "circle-zones-c",
     "circle-radial-passive", "circle-radial-fiber12", "circle-circumferential-passive",
     "circle-circumferential-fiber12", "circle-isotropic-passive", "rect-a", "rect-b", "rect-c",
     "circle-isotropic-matrix10-voltage", "circle-matrix10-voltage"]
    + [f"circle-spiral{a}-{kind}" for a in (15, 30, 45, 60, 75) for kind in ("passive", "fiber12")]
)


def test_catalog_holds_every_scene_of_model_md():
    assert sorted(catalog_names()) == sorted(MODEL_MD_CATALOG)
    assert DEFAULT_SCENE in catalog_names()


@pytest.mark.parametrize("name", MODEL_MD_CATALOG)
def test_catalog_scene_loads_and_round_trips_through_show(name, tmp_path):
    scene = load_scene(name)
    assert scene.name == name
    path = tmp_path / f"{name}.toml"
    path.write_text(scene.to_toml())
    assert load_scene(str(path)) == scene


def test_catalog_scenes_say_what_the_paper_says():
    assert load_scene("circle-fiber12").zones[0].fiber_field_V_per_m == 12e6
    assert load_scene("circle-matrix10").zones[0].matrix_field_V_per_m == 10e6
    zones = load_scene("circle-zones-a").zones
    assert [(z.region, z.matrix_field_MV_per_m, z.fiber_field_MV_per_m) for z in zones] == [("x<0", 8.0, 0.0), ("x>0", 0.0, 10.0)]
    assert load_scene("circle-spiral45-fiber12").fibers.angle_deg == 45.0
    assert load_scene("circle-matrix10-voltage").load.field_mode == "nominal"
    iso = load_scene("circle-isotropic-passive").material
    assert iso.mu_feq_Pa == 0.0 and iso.mu_fneq_Pa == 0.0
    rect = load_scene("rect-a")
    assert (rect.geometry.length_mm, rect.geometry.width_mm, rect.load.pressure_Pa) == (40.0, 30.0, 50.0)
    assert load_scene("circle-passive").geometry.radius_m == pytest.approx(0.01)


def test_axisymmetry_is_read_from_the_scene():
    assert load_scene("circle-spiral30-fiber12").is_axisymmetric
    assert load_scene("circle-isotropic-passive").is_axisymmetric
    assert not load_scene("circle-fiber12").is_axisymmetric  # uniform y fibers
    assert not load_scene("rect-b").is_axisymmetric


def test_overrides_reach_nested_keys_and_zones():
    scene = load_scene("circle-fiber12", ["load.pressure_Pa=50", "zones.0.fiber_field_MV_per_m=6",
                                          "protocol.steady=false", "fibers.architecture=radial"])
    assert scene.load.pressure_Pa == 50.0
    assert scene.zones[0].fiber_field_MV_per_m == 6.0
    assert scene.protocol.steady is False
    assert scene.fibers.architecture == "radial"


def _raw(name="circle-fiber12"):
    return copy.deepcopy(read_raw(name))


def _bad(change):
    raw = _raw()
    change(raw)
    return raw


BAD_SCENES = {
    "unknown top key": (lambda r: r.update(colour="red"), "colour is not a scene key"),
    "unknown section key": (lambda r: r["geometry"].update(radius_m=0.01), "geometry.radius_m is not a scene key"),
    "wrong type": (lambda r: r["load"].update(pressure_Pa="high"), "load.pressure_Pa must be a number"),
    "bool for number": (lambda r: r["material"].update(mu_kPa=True), "material.mu_kPa must be a number"),
    "unknown shape": (lambda r: r["geometry"].update(shape="square"), "geometry.shape must be one of"),
    "negative radius": (lambda r: r["geometry"].update(radius_mm=-1.0), "geometry.radius_mm must be > 0"),
    "thick sheet": (lambda r: r["geometry"].update(thickness_mm=6.0), "geometry.thickness_mm = 6.0 is not a sheet"),
    "rectangle key on circle": (lambda r: r["geometry"].update(length_mm=40.0), "geometry.length_mm is not a key of a circle"),
    "bad modulus": (lambda r: r["material"].update(mu_kPa=0.0), "material.mu_kPa must be > 0, got 0.0"),
    "bad viscosity": (lambda r: r["material"].update(eta_bar_s=0.0), "material.eta_bar_s must be > 0"),
    "unknown architecture": (lambda r: r["fibers"].update(architecture="woven"), "fibers.architecture must be one of"),
    "spiral angle": (lambda r: r["fibers"].update(architecture="spiral", angle_deg=120.0), "fibers.angle_deg of a spiral"),
    "unknown mode": (lambda r: r["load"].update(field_mode="voltage"), "load.field_mode must be one of"),
    "unknown region": (lambda r: r["zones"][0].update(region="x<5"), "zones[0].region must be one of"),
    "overlapping zones": (lambda r: r["zones"].append({"region": "x<0", "matrix_field_MV_per_m": 8.0}), "zones[1].region 'x<0' overlaps zones[0].region 'all'"),
    "overlapping half planes": (lambda r: r.update(zones=[{"region": "x<0", "fiber_field_MV_per_m": 1.0}, {"region": "y>0", "fiber_field_MV_per_m": 1.0}]), "zones[1].region 'y>0' overlaps"),
    "empty zone": (lambda r: r["zones"].append({"region": "x<0"}), "zones[1] is empty"),
    "negative field": (lambda r: r["zones"][0].update(fiber_field_MV_per_m=-12.0), "zones[0].fiber_field_MV_per_m = -12.0 MV/m must lie in [0, 1e+10] V/m"),
    "field beyond breakdown": (lambda r: r["zones"][0].update(matrix_field_MV_per_m=2e4), "zones[0].matrix_field_MV_per_m = 20000.0 MV/m must lie in"),
    "zone key": (lambda r: r["zones"][0].update(voltage=3.0), "zones[0].voltage is not a scene key"),
    "end before step": (lambda r: r["protocol"].update(end_s=0.2), "protocol.end_s = 0.2 must be later"),
    "inertia": (lambda r: r["protocol"].update(inertia=True), "protocol.inertia is not a scene key: every model is "
                "quasi-static (the full field, the reduced rungs, the FMU); a dynamic model would need it"),
    "density": (lambda r: r["protocol"].update(density_kg_per_m3=1000.0), "a dynamic model would need it"),
    "pressure ramp": (lambda r: r["protocol"].update(pressure_ramp_s=0.2), "a model of the inflation in time would need it"),
    "missing name": (lambda r: r.pop("name"), "name is required"),
    "missing architecture": (lambda r: r["fibers"].pop("architecture"), "fibers.architecture is required"),
}


@pytest.mark.parametrize("case", list(BAD_SCENES))
def test_bad_scene_gets_its_own_clear_error(case):
    change, message = BAD_SCENES[case]
    with pytest.raises(SceneError) as err:
        scene_from_dict(_bad(change))
    assert message in str(err.value)


def test_isotropic_sheet_refuses_fiber_moduli_and_fiber_fields():
    raw = _raw("circle-isotropic-passive")
    raw["material"]["mu_feq_ratio"] = 1.0
    with pytest.raises(SceneError, match="material.mu_feq_ratio must be 0"):
        scene_from_dict(raw)
    raw = _raw("circle-isotropic-passive")
    raw["zones"] = [{"region": "all", "fiber_field_MV_per_m": 5.0}]
    with pytest.raises(SceneError, match="needs fibers"):
        scene_from_dict(raw)


def test_polar_fibers_need_a_circle():
    with pytest.raises(SceneError, match="needs a circle"):
        load_scene("rect-a", ["fibers.architecture=radial", "fibers.angle_deg=0.0"])


def test_unknown_scene_and_bad_overrides_are_named():
    with pytest.raises(SceneError, match="unknown scene 'circle-nope'"):
        load_scene("circle-nope")
    with pytest.raises(SceneError, match="expected dotted.key=value"):
        apply_overrides(_raw(), ["load.pressure_Pa"])
    with pytest.raises(SceneError, match="zones.3 is not an existing zone index"):
        apply_overrides(_raw(), ["zones.3.fiber_field_MV_per_m=1"])
    with pytest.raises(SceneError, match="load.pressure_Pa.x is not a scene section|load.pressure_Pa is not a scene section"):
        apply_overrides(_raw(), ["load.pressure_Pa.x=1"])


def test_invalid_toml_is_reported_with_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("name = \n")
    with pytest.raises(SceneError, match="not valid TOML"):
        load_scene(str(path))
