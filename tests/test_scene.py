"""Scene contract: presets, overrides by name, validation naming the field, one home per parameter."""

import dataclasses
import math

import pytest

from huddle_env.scene import SECTIONS, Scene, parameter_table


def test_paper_preset_matches_article():
    s = Scene.paper()
    assert (s.domain.length_x, s.domain.length_y, s.domain.grid_spacing) == (100.0, 50.0, 0.25)  # the article's grid
    assert s.domain.shape == (400, 200)
    assert Scene.paper(numerics="accurate").domain.shape == (400, 200)
    assert Scene.paper(numerics="fast").domain.shape == (200, 100)  # the fast preset's 0.5 m
    assert s.penguins.n_penguins == 200
    assert s.numerics.duration == 7200.0
    assert s.numerics.wind_refresh_interval == 30.0
    assert s.behaviour.smoothing_length == 10.0
    assert Scene.paper(n_penguins=800).penguins.n_penguins == 800


def test_training_preset_is_smaller():
    t, p = Scene.training(), Scene.paper()
    assert t.domain.shape[0] * t.domain.shape[1] < p.domain.shape[0] * p.domain.shape[1] / 4  # same spacing, 1/6.25 of the area
    assert t.name == "training"


def test_training_scene_takes_the_training_numerics_and_converged_gives_the_field_defaults_back():
    """Scene.training's default is numerics="quick"; numerics="default" (built with it, or replaced onto
    it) gives the scene with every numerical field at its default; any preset applied over another leaves
    none of the other's fields behind."""
    from huddle_env.envs.parallel import HuddleParallelEnv
    from huddle_env.scene import NUMERICS_PRESETS

    t = Scene.training()
    assert NUMERICS_PRESETS["quick"] and all(t.get(k) == v for k, v in NUMERICS_PRESETS["quick"].items())
    plain = Scene(name="training").replace(length_x=40.0, length_y=20.0, placement_region=(8.0, 26.0, 4.0, 16.0),
                                           duration=1800.0, wind_spinup_time=16.0, n_penguins=30)
    assert Scene.training(numerics="default") == plain == t.replace(numerics="default") != t
    assert HuddleParallelEnv(scene="training", numerics="default").scene == plain
    for name in NUMERICS_PRESETS:
        assert t.replace(numerics=name) == plain.replace(numerics=name) == Scene.training(numerics=name)
    assert Scene.training(numerics="fast", heat_every=3).numerics.heat_every == 3  # fields beside a preset win
    # the quick preset is the fast preset's grid with the longer heat step, the shorter settle and the χ skip
    tr, fa = Scene.training().numerics, Scene.training(numerics="fast").numerics
    assert Scene.training().domain.grid_spacing == Scene.training(numerics="fast").domain.grid_spacing == 0.5
    assert (tr.heat_every, tr.wind_settle_time, tr.wind_refresh_solid_tolerance) == (20, 0.5, 0.03)
    assert (fa.heat_every, fa.wind_settle_time, fa.wind_refresh_solid_tolerance) == (5, 1.5, 0.0)
    assert tr.heat_tolerance == fa.heat_tolerance == 1e-5


def test_every_field_has_unit_source_and_doc():
    allowed = {"article", "field data", "assumption", "calibration", "numerics"}
    for _, cls in SECTIONS:
        for f in dataclasses.fields(cls):
            assert f.metadata["unit"], f.name
            assert f.metadata["source"] in allowed, f.name
            assert f.metadata["doc"], f.name
    table = parameter_table()
    for name in Scene.field_names():
        assert f"`{name}`" in table


def test_field_names_are_unique_across_sections():
    names = [f.name for _, cls in SECTIONS for f in dataclasses.fields(cls)]
    assert len(names) == len(set(names))


def test_replace_routes_by_name_and_leaves_original():
    s = Scene.paper()
    t = s.replace(air_temperature=-40.0, n_penguins=10, coupling_dt=0.25, body_dt=0.05)
    assert t.air.air_temperature == -40.0 and t.penguins.n_penguins == 10
    assert t.numerics.coupling_dt == 0.25
    assert s.air.air_temperature == -25.0
    assert Scene.from_dict(t.as_dict()) == t


@pytest.mark.parametrize(
    "key,value",
    [("n_penguins", 0), ("n_penguins", -3), ("n_penguins", 2.5), ("grid_spacing", 0.0),
     ("grid_spacing", math.nan), ("length_x", math.inf), ("wind_speed", -1.0),
     ("eddy_diffusivity", math.nan), ("placement", "everywhere"), ("direction", "north"),
     ("placement_region", (0, 1, 2)), ("placement_region", (10, 5, 0, 10)),
     ("placement_region", (0.0, 200.0, 0.0, 10.0)), ("wind_cfl", 1.5), ("projection_iterations", 0),
     ("length_x", 100.1), ("body_dt", 5.0), ("upper_critical_temperature", -20.0),
     ("contact_distance", 0.3), ("air_temperature", "cold")],
)
def test_invalid_values_name_the_field(key, value):
    with pytest.raises(ValueError, match=key if key not in ("length_x",) else "length_x"):
        Scene.paper(**{key: value})


def test_unknown_keyword_raises():
    with pytest.raises(ValueError, match="unknown scene parameter 'speed'"):
        Scene.paper(speed=3.0)
    with pytest.raises(ValueError, match="unknown preset"):
        Scene.preset("arctic")


def test_parameter_table_is_generated_from_the_code():
    """docs/parameters.md carries the table generated from the scene's fields (benchmarks/readme.py writes it)."""
    from pathlib import Path

    from huddle_env.scene import README_BEGIN, README_END

    text = (Path(__file__).resolve().parents[1] / "docs" / "parameters.md").read_text()
    assert README_BEGIN in text
    table = text.split(README_BEGIN, 1)[1].split(README_END, 1)[0].strip()
    assert table == parameter_table().strip(), "docs/parameters.md: run `python benchmarks/readme.py`"


def _keyword_defaults(fn) -> dict:
    import inspect

    return {k: v.default for k, v in inspect.signature(fn).parameters.items() if v.default is not inspect._empty}


def test_module_defaults_are_the_scene_defaults():
    """One home per parameter: every module constant and keyword default that stands for a scene
    parameter equals that parameter's default in the Scene (the modules read them from there)."""
    from huddle_env import analysis as metrics
    from huddle_env import coupling
    from huddle_env.colony import sph, thermal
    from huddle_env.flow import heat, wind
    from huddle_env.scene import default

    s = Scene()
    get = s.get
    assert all(default(k) == get(k) for k in Scene.field_names())
    with pytest.raises(ValueError, match="unknown scene parameter"):
        default("drive")
    constants = {
        (thermal, "BODY_TEMPERATURE"): "body_temperature", (thermal, "CONDUCTANCE"): "conductance",
        (thermal, "EXPOSED_AREA"): "exposed_area", (thermal, "DRIVE_SLOPE"): "drive_slope",
        (thermal, "LOWER_CRITICAL_TEMPERATURE"): "lower_critical_temperature",
        (thermal, "UPPER_CRITICAL_TEMPERATURE"): "upper_critical_temperature",
        (sph, "SMOOTHING_LENGTH"): "smoothing_length", (sph, "BODY_RADIUS"): "body_radius",
        (sph, "HARD_CORE_DISTANCE"): "hard_core_distance", (sph, "CONTACT_DISTANCE"): "contact_distance",
        (sph, "CONTACT_STIFFNESS"): "contact_stiffness", (sph, "MAX_SPEED"): "max_speed",
        (sph, "DAMPING_TIME"): "damping_time", (sph, "REST_DENSITY"): "sph_rest_density",
        (sph, "PRESSURE_STIFFNESS"): "sph_pressure_stiffness",
        (wind, "DEFAULT_CFL"): "wind_cfl", (wind, "DEFAULT_ADVECTION"): "wind_advection",
        (wind, "DEFAULT_PROJECTION_ITERATIONS"): "projection_iterations",
    }
    for (module, name), field in constants.items():
        assert getattr(module, name) == get(field), f"{module.__name__}.{name} != Scene {field}"
    keywords = {
        thermal.metabolic_heat_loss: {"body_temperature": "body_temperature", "conductance": "conductance",
                                      "area": "exposed_area"},
        thermal.in_thermoneutral_zone: {"lower": "lower_critical_temperature", "upper": "upper_critical_temperature"},
        thermal.huddle_drive: {"lower": "lower_critical_temperature", "upper": "upper_critical_temperature",
                               "slope": "drive_slope"},
        metrics.tnz_fraction: {"lower": "lower_critical_temperature", "upper": "upper_critical_temperature"},
        sph.cubic_spline_kernel: {"h": "smoothing_length"},
        sph.density: {"h": "smoothing_length"},
        sph.equation_of_state: {"rest_density": "sph_rest_density", "stiffness": "sph_pressure_stiffness"},
        sph.pressure_acceleration: {"h": "smoothing_length", "rest_density": "sph_rest_density",
                                    "stiffness": "sph_pressure_stiffness"},
        sph.resolve_overlaps: {"min_distance": "hard_core_distance"},
        sph.stable_body_time_step: {"contact_stiffness": "contact_stiffness", "hard_core_distance": "hard_core_distance",
                                    "contact_distance": "contact_distance", "max_speed": "max_speed",
                                    "damping_time": "damping_time"},
        sph.local_crowd_centre: {"h": "smoothing_length"},
        sph.huddle_direction: {"mode": "direction", "h": "smoothing_length"},
        wind.WindSolver: {"cfl": "wind_cfl", "advection": "wind_advection",
                          "projection_iterations": "projection_iterations"},
        heat.HeatSolver: {"diffusivity": "eddy_diffusivity", "ambient": "air_temperature",
                          "layer_height": "layer_height", "air_density": "air_density",
                          "air_heat_capacity": "air_heat_capacity",
                          "vertical_exchange_time": "vertical_exchange_time", "advection": "heat_advection",
                          "cfl": "heat_cfl", "implicit_tolerance": "heat_tolerance"},
    }
    cells = coupling.ring_offset_cells(get("exposure_offset"), get("grid_spacing"))
    for fn in (coupling.exposure_ring, coupling.ring_offsets):  # the scene's metres on the scene's grid
        assert _keyword_defaults(fn)["offset_cells"] == cells, f"{fn.__qualname__}(offset_cells=...) != Scene"
    for fn, fields in keywords.items():
        got = _keyword_defaults(fn)
        for kw, field in fields.items():
            assert got[kw] == get(field), f"{fn.__qualname__}({kw}=...) default {got[kw]!r} != Scene {field} {get(field)!r}"


def test_numerics_presets_apply_and_fields_beside_them_win():
    from huddle_env.scene import NUMERICS_PRESETS

    ref = Scene.paper(numerics="reference")
    assert ref.domain.grid_spacing == 0.25 and ref.numerics.coupling_dt == 0.02
    assert ref.numerics.wind_refresh_interval == 0.0 and ref.numerics.wind_advection == "limited"
    assert ref.numerics.heat_every == 1 and ref.numerics.body_dt == 0.02  # every field on the 0.02 s step
    for name in ("accurate", "article"):  # the article presets keep the article's stepping
        nm = Scene.paper(numerics=name).numerics
        assert (nm.heat_every, nm.heat_tolerance, nm.wind_cfl, nm.wind_settle_time, nm.wind_settle_passes) == (1, 1e-8, 0.5, 3.0, 0)
    assert Scene.paper(numerics="default") == Scene.paper()  # converged = the field defaults
    for name in ("accurate", "article", "reference", "fast"):  # no χ skip outside the default and quick presets
        assert Scene.paper(numerics=name).numerics.wind_refresh_solid_tolerance == 0.0
    mixed = Scene.training(numerics="article", coupling_dt=0.04)
    assert mixed.numerics.coupling_dt == 0.04 and mixed.numerics.body_dt == 0.02
    for name, values in NUMERICS_PRESETS.items():
        sc = Scene.paper(numerics=name)
        assert all(sc.get(k) == v for k, v in values.items())


@pytest.mark.parametrize("bad", ["swift", 3, None.__class__])
def test_unknown_numerics_preset_is_refused(bad):
    with pytest.raises(ValueError, match="numerics"):
        Scene.paper(numerics=bad)


def test_every_parameter_reads_by_its_flat_name_as_it_is_built():
    """``Scene.paper(duration=…)`` builds by flat name, so ``scene.duration`` reads by it: the same value as
    its section's field and as ``scene.get``; names that are no parameter raise AttributeError naming them."""
    import copy
    import pickle

    scene = Scene.training(n_penguins=7, duration=600.0, air_temperature=-31.0)
    assert (scene.duration, scene.n_penguins, scene.air_temperature) == (600.0, 7, -31.0)
    for name in Scene.field_names():
        assert getattr(scene, name) == scene.get(name), name
        assert name in dir(scene)
    with pytest.raises(AttributeError, match="no_such_parameter"):
        scene.no_such_parameter  # noqa: B018
    assert not hasattr(scene, "__array__")
    with pytest.raises(dataclasses.FrozenInstanceError):
        scene.duration = 5.0
    assert pickle.loads(pickle.dumps(scene)) == scene == copy.deepcopy(scene)
