"""Tests of the scene parameters (solver.scene, solver.units): defaults, units, overrides,
validation messages, to_dict, derived quantities and the scene files in runs/.

Pure Python and fast: nothing here imports dolfinx.
"""
import json
import math
import tomllib
from dataclasses import fields
from pathlib import Path

import pytest

from solver.scene import TABLES, Scene, SceneError, build_scene, load_scene
from solver.units import UNITS, to_si

RUNS = Path(__file__).resolve().parent.parent / "runs"
RUN_FILES = sorted(RUNS.glob("*.toml"))


def dimensional_fields():
    """(table, key, quantity) of every numeric scene parameter that carries a unit."""
    return [(t, f.name, f.metadata["quantity"]) for t, cls in TABLES.items() for f in fields(cls)
            if f.metadata.get("kind") == "number" and f.metadata["quantity"] != "dimensionless"]


# ---------------------------------------------------------------- defaults: Ch. 4, Table 4.1

TABLE_4_1 = [
    ("tape", "youngs_modulus", 5e9),
    ("tape", "poisson_ratio", 0.3),
    ("tape", "density", 1400.0),
    ("tape", "thickness", 7e-6),
    ("tape", "width", 12.7e-3),
    ("tape", "length", 7.1e-3),
    ("roller", "radius", 7.5e-3),
    ("roller", "land_width", 300e-6),
    ("roller", "groove_width", 500e-6),
    ("roller", "grooved", True),
    ("operation", "tension", 0.7),
    ("operation", "tape_speed", 6.0),
    ("air", "viscosity", 1.81e-5),
    ("air", "mean_free_path", 6.35e-8),
    ("air", "ambient_pressure", 101.3e3),
    ("contact", "engagement_height", 90e-9),
    ("analysis", "domain", "full-width"),
    ("analysis", "kind", "steady"),
]


@pytest.mark.parametrize("make", [load_scene, Scene, lambda: build_scene({})],
                         ids=["load_scene", "Scene", "build_scene"])
@pytest.mark.parametrize("table, key, expected", TABLE_4_1, ids=[f"{t}.{k}" for t, k, _ in TABLE_4_1])
def test_defaults_are_table_4_1(make, table, key, expected):
    assert getattr(getattr(make(), table), key) == pytest.approx(expected, rel=1e-15)


def test_default_wrap_is_quarter_and_three_quarters_of_span():
    s = load_scene()
    assert s.roller.wrap_start == pytest.approx(s.tape.length / 4, rel=1e-15)
    assert s.roller.wrap_end == pytest.approx(3 * s.tape.length / 4, rel=1e-15)


@pytest.mark.parametrize("length", ["7.1 mm", "7.23 mm", "10 mm"])
def test_default_wrap_follows_the_span(length):
    s = load_scene(None, [f"tape.length={length}"])
    assert s.roller.wrap_start == pytest.approx(s.tape.length / 4, rel=1e-15)
    assert s.roller.wrap_end == pytest.approx(3 * s.tape.length / 4, rel=1e-15)


@pytest.mark.parametrize("speed, si", [("6 m/s", 6.0), ("2 m/s", 2.0), ("0", 0.0), ("500 mm/s", 0.5)])
def test_roller_speed_defaults_to_tape_speed(speed, si):
    s = load_scene(None, [f"operation.tape_speed={speed}"])
    assert s.operation.roller_speed == s.operation.tape_speed  # resolved: no slip
    assert s.roller_speed == s.operation.tape_speed == si


def test_roller_speed_can_be_set():
    s = load_scene(None, ["operation.roller_speed=3 m/s"])
    assert s.roller_speed == 3.0 and s.operation.tape_speed == 6.0


# ---------------------------------------------------------------- units

UNIT_CASES = [
    ("length", "300 um", 300e-6), ("length", "7.1 mm", 7.1e-3), ("length", "90 nm", 90e-9),
    ("length", "12.7 mm", 12.7e-3), ("length", "7 µm", 7e-6), ("length", "7 micron", 7e-6),
    ("length", "1.5 cm", 1.5e-2), ("length", "0.0071 m", 7.1e-3), ("length", "63.5 nm", 6.35e-8),
    ("length", "300um", 300e-6), ("length", "3e2 um", 300e-6), ("length", ".5 mm", 0.5e-3),
    ("length", "  7 um  ", 7e-6), ("length", "+7 um", 7e-6), ("length", "-7 um", -7e-6),
    ("pressure", "5 GPa", 5e9), ("pressure", "9 GPa", 9e9), ("pressure", "101.3 kPa", 101.3e3),
    ("pressure", "100 Pa", 100.0), ("pressure", "2 MPa", 2e6), ("pressure", "1 bar", 1e5),
    ("force", "0.7 N", 0.7), ("force", "700 mN", 0.7), ("force", "500 mN", 0.5),
    ("speed", "6 m/s", 6.0), ("speed", "500 mm/s", 0.5),
    ("density", "1400 kg/m^3", 1400.0), ("density", "3000 kg/m3", 3000.0),
    ("density", "1.4 g/cm^3", 1400.0), ("density", "3 g/cm3", 3000.0),
    ("viscosity", "1.81e-5 Pa s", 1.81e-5), ("viscosity", "1.81e-5 Pa*s", 1.81e-5),
    ("viscosity", "1.81e-5 Pa.s", 1.81e-5), ("viscosity", "0.0181 mPa s", 1.81e-5),
    ("time", "5 ns", 5e-9), ("time", "2 ms", 2e-3), ("time", "3 us", 3e-6), ("time", "1 s", 1.0),
    ("dimensionless", "0.3", 0.3), ("dimensionless", "1.3", 1.3),
]


@pytest.mark.parametrize("quantity, text, expected", UNIT_CASES,
                         ids=[f"{q}:{t.strip()}" for q, t, _ in UNIT_CASES])
def test_unit_strings_convert_exactly(quantity, text, expected):
    # exact: "7.1 mm" must be the same double as 7.1e-3 (compared against lengths given in SI)
    assert to_si("key", text, quantity) == expected


ALL_UNITS = [(q, u, f) for q, table in UNITS.items() for u, f in table.items() if u]


@pytest.mark.parametrize("quantity, unit, factor", ALL_UNITS, ids=[f"{q}:{u}" for q, u, _ in ALL_UNITS])
def test_every_unit_spelling_converts(quantity, unit, factor):
    assert to_si("key", f"1 {unit}", quantity) == factor
    assert to_si("key", f"2.5 {unit}", quantity) == pytest.approx(2.5 * factor, rel=1e-15)


SCENE_UNIT_CASES = [
    ("tape.thickness", "6.4 um", 6.4e-6), ("tape.width", "12.7 mm", 12.7e-3),
    ("contact.engagement_height", "90 nm", 90e-9), ("tape.youngs_modulus", "9 GPa", 9e9),
    ("air.ambient_pressure", "101.3 kPa", 101.3e3), ("contact.compliance", "100 Pa", 100.0),
    ("operation.tension", "0.5 N", 0.5), ("operation.tension", "300 mN", 0.3),
    ("operation.tape_speed", "2 m/s", 2.0), ("operation.tape_speed", "500 mm/s", 0.5),
    ("tape.density", "3000 kg/m^3", 3000.0), ("air.viscosity", "1.81e-5 Pa s", 1.81e-5),
    ("tape.poisson_ratio", "0.25", 0.25), ("numerics.h_land_edge", "9.03 um", 9.03e-6),
]


@pytest.mark.parametrize("dotted, text, expected", SCENE_UNIT_CASES,
                         ids=[f"{d}={t}" for d, t, _ in SCENE_UNIT_CASES])
def test_unit_strings_in_scene(dotted, text, expected):
    table, key = dotted.split(".")
    from_data = build_scene({table: {key: text}})
    from_set = load_scene(None, [f"{dotted}={text}"])
    assert getattr(getattr(from_data, table), key) == expected
    assert getattr(getattr(from_set, table), key) == expected


BARE_CASES = [("tape", "thickness", 6.4e-6), ("tape", "youngs_modulus", 9_000_000_000),
              ("tape", "density", 3000), ("operation", "tension", 0.5), ("roller", "radius", 7.615e-3),
              ("air", "viscosity", 1.81e-5), ("numerics", "growth", 1.2)]


@pytest.mark.parametrize("table, key, value", BARE_CASES, ids=[f"{t}.{k}" for t, k, _ in BARE_CASES])
def test_bare_numbers_are_si(table, key, value):
    got = getattr(getattr(build_scene({table: {key: value}}), table), key)
    assert got == value and isinstance(got, float)
    assert getattr(getattr(load_scene(None, [f"{table}.{key}={value!r}"]), table), key) == value


def test_length_given_in_mm_equals_default_in_si():
    """Regression: a float product made "7.1 mm" 0.007099999999999999 < 7.1e-3."""
    s = load_scene(None, ["tape.length=7.1 mm", "tape.width=12.7 mm", "roller.land_width=300 um"])
    assert s.tape == load_scene().tape and s.roller == load_scene().roller


# ---------------------------------------------------------------- overrides

OVERRIDE_CASES = [
    ("tape.thickness=6.4e-6", "tape", "thickness", 6.4e-6),
    ("tape.density=3000", "tape", "density", 3000.0),
    ("numerics.degree=3", "numerics", "degree", 3),
    ("numerics.max_it=20", "numerics", "max_it", 20),
    ("roller.grooved=false", "roller", "grooved", False),
    ("air.compressible=false", "air", "compressible", False),
    ("numerics.rigid_vi=true", "numerics", "rigid_vi", True),
    ("output.fields=false", "output", "fields", False),
    ("contact.model=rigid", "contact", "model", "rigid"),
    ("air.slip=none", "air", "slip", "none"),
    ("analysis.domain=single-land", "analysis", "domain", "single-land"),
    ("analysis.kind=transient", "analysis", "kind", "transient"),
    ("output.directory=results/x", "output", "directory", "results/x"),
    ('contact.model="rigid"', "contact", "model", "rigid"),
    ("roller.land_width=50 um", "roller", "land_width", 50e-6),
    ('roller.land_width="50 um"', "roller", "land_width", 50e-6),
    ("roller.land_width = 50 um ", "roller", "land_width", 50e-6),
    ("operation.tension=500 mN", "operation", "tension", 0.5),
    ("tape.youngs_modulus=9 GPa", "tape", "youngs_modulus", 9e9),
    ("roller.pattern_offset=0", "roller", "pattern_offset", 0.0),
]


# an override that its scene must allow: the VI is for the rigid model's dry contact
CONTEXT = {"numerics.rigid_vi=true": ["contact.model=rigid", "operation.tape_speed=0"]}


@pytest.mark.parametrize("text, table, key, expected", OVERRIDE_CASES, ids=[c[0] for c in OVERRIDE_CASES])
def test_override(text, table, key, expected):
    given = [*CONTEXT.get(text, []), text]
    for scene in (load_scene(None, given), build_scene({}, given)):
        got = getattr(getattr(scene, table), key)
        assert got == expected and type(got) is type(expected)


def test_override_applies_on_top_of_data_and_file(tmp_path):
    data = {"roller": {"land_width": "137 um", "groove_width": "245 um"}, "contact": {"model": "asperity"}}
    s = build_scene(data, ["roller.land_width=50 um", "contact.model=rigid"])
    assert (s.roller.land_width, s.roller.groove_width, s.contact.model) == (50e-6, 245e-6, "rigid")
    path = tmp_path / "scene.toml"
    path.write_text('[roller]\nland_width = "137 um"\ngroove_width = "245 um"\n')
    s = load_scene(path, ["roller.land_width=50 um"])
    assert (s.roller.land_width, s.roller.groove_width) == (50e-6, 245e-6)


def test_later_override_wins():
    assert load_scene(None, ["operation.tension=0.3 N", "operation.tension=0.9 N"]).operation.tension == 0.9


# ---------------------------------------------------------------- errors

def assert_refused(data, overrides, *fragments):
    with pytest.raises(SceneError) as err:
        build_scene(data, overrides)
    for fragment in fragments:
        assert fragment in str(err.value), f"{fragment!r} not in {str(err.value)!r}"


def S(*overrides):
    return ({}, list(overrides))


def D(table, key, value):
    return ({table: {key: value}}, [])


ERROR_CASES = {
    # unknown table / key
    "unknown table (file)": ({"tapes": {"thickness": 1e-6}}, [], "tapes", "allowed"),
    "unknown table (--set)": (*S("belt.thickness=1"), "belt.thickness", "belt", "allowed"),
    "table not a table": ({"tape": 5}, [], "[tape]"),
    "unknown key (file)": (*D("tape", "colour", 1), "tape.colour", "thickness"),
    "unknown key (--set)": (*S("roller.wrap_angle=105"), "roller.wrap_angle", "wrap_start"),
    "unknown key, other table": (*S("air.radius=7 mm"), "air.radius"),
    # wrong unit kind
    "length given in GPa": (*S("tape.thickness=5 GPa"), "tape.thickness", "5 GPa", "length", "um"),
    "pressure given in mm": (*S("tape.youngs_modulus=5 mm"), "tape.youngs_modulus", "5 mm", "GPa"),
    "force given in m/s": (*S("operation.tension=0.7 m/s"), "operation.tension", "0.7 m/s", "mN"),
    "speed given in N": (*S("operation.tape_speed=6 N"), "operation.tape_speed", "6 N", "m/s"),
    "density given in Pa": (*S("tape.density=1400 Pa"), "tape.density", "1400 Pa", "kg/m^3"),
    "viscosity given in Pa": (*S("air.viscosity=1.8e-5 Pa"), "air.viscosity", "1.8e-5 Pa", "Pa s"),
    "unit on a dimensionless": (*S("tape.poisson_ratio=0.3 um"), "tape.poisson_ratio", "0.3 um"),
    "unknown unit": (*S("tape.thickness=7 inch"), "tape.thickness", "7 inch"),
    # malformed numbers
    "word for a number": (*S("tape.thickness=abc"), "tape.thickness", "abc"),
    "unit before number": (*D("tape", "thickness", "um 7"), "tape.thickness", "um 7"),
    "two points": (*D("tape", "thickness", "7..1 um"), "tape.thickness", "7..1 um"),
    "decimal comma": (*D("tape", "thickness", "7,1 um"), "tape.thickness", "7,1 um"),
    "empty string": (*D("tape", "thickness", ""), "tape.thickness", "''"),
    "empty --set value": (*S("tape.thickness="), "tape.thickness", "''"),
    "list for a number": (*D("tape", "thickness", [1, 2]), "tape.thickness", "[1, 2]"),
    "bool for a number": (*D("tape", "thickness", True), "tape.thickness", "True"),
    "nan": (*S("tape.thickness=nan"), "tape.thickness", "nan"),
    "inf string": (*D("tape", "thickness", "1e400 m"), "tape.thickness", "1e400 m"),
    # > 0 required (the value is shown in SI)
    "zero thickness": (*S("tape.thickness=0"), "tape.thickness", "0", "> 0"),
    "negative thickness": (*S("tape.thickness=-7e-6"), "tape.thickness", "-7e-06", "> 0"),
    "negative thickness in um": (*S("tape.thickness=-7 um"), "tape.thickness", "-7e-06", "> 0"),
    "negative modulus": (*S("tape.youngs_modulus=-5 GPa"), "tape.youngs_modulus", "-5e+09", "> 0"),
    "zero density": (*S("tape.density=0"), "tape.density", "0", "> 0"),
    "zero width": (*S("tape.width=0 mm"), "tape.width", "0", "> 0"),
    "zero length": (*S("tape.length=0"), "tape.length", "0", "> 0"),
    "zero radius": (*S("roller.radius=0"), "roller.radius", "0", "> 0"),
    "negative land": (*S("roller.land_width=-50 um"), "roller.land_width", "-5e-05", "> 0"),
    "zero groove": (*S("roller.groove_width=0 um"), "roller.groove_width", "0", "> 0"),
    "zero tension": (*S("operation.tension=0 N"), "operation.tension", "0", "> 0"),
    "negative tension": (*S("operation.tension=-0.7"), "operation.tension", "-0.7", "> 0"),
    "negative speed": (*S("operation.tape_speed=-1"), "operation.tape_speed", "-1", ">= 0"),
    "speed too high": (*S("operation.tape_speed=60 m/s"), "operation.tape_speed", "60", "<= 50"),
    "negative roller speed": (*S("operation.roller_speed=-1"), "operation.roller_speed", "-1"),
    "zero viscosity": (*S("air.viscosity=0"), "air.viscosity", "0", "> 0"),
    "negative mean free path": (*S("air.mean_free_path=-1 nm"), "air.mean_free_path", "-1e-09"),
    "zero ambient pressure": (*S("air.ambient_pressure=0 kPa"), "air.ambient_pressure", "0"),
    "zero compliance": (*S("contact.compliance=0"), "contact.compliance", "0", "> 0"),
    "zero sigma": (*S("contact.engagement_height=0 nm"), "contact.engagement_height", "0"),
    "zero mesh size": (*S("numerics.h_land=0"), "numerics.h_land", "0", "> 0"),
    "zero penalty": (*S("numerics.penalty=0"), "numerics.penalty", "0", "> 0"),
    "rtol 1": (*S("numerics.rtol=1"), "numerics.rtol", "1", "< 1"),
    "growth < 1": (*S("numerics.growth=0.9"), "numerics.growth", "0.9", ">= 1"),
    "zero wrap_start": (*S("roller.wrap_start=0"), "roller.wrap_start", "0", "> 0"),
    # Poisson ratio
    "nu = 0.5": (*S("tape.poisson_ratio=0.5"), "tape.poisson_ratio", "0.5", "< 0.5"),
    "nu = 0.6": (*S("tape.poisson_ratio=0.6"), "tape.poisson_ratio", "0.6", "< 0.5"),
    "nu = -1": (*S("tape.poisson_ratio=-1"), "tape.poisson_ratio", "-1", "> -1"),
    # choices
    "slip": (*S("air.slip=full"), "air.slip", "full", "pressure-dependent", "ambient", "none"),
    "model": (*S("contact.model=elastic"), "contact.model", "elastic", "asperity", "rigid"),
    "model bool": (*S("contact.model=true"), "contact.model", "True", "rigid"),
    "domain": (*S("analysis.domain=half-width"), "analysis.domain", "half-width", "single-land"),
    "kind": (*S("analysis.kind=modal"), "analysis.kind", "modal", "steady", "transient"),
    "choice case": (*S("analysis.kind=Steady"), "analysis.kind", "Steady"),
    # flags
    "flag 1": (*S("roller.grooved=1"), "roller.grooved", "1", "true or false"),
    "flag yes": (*S("roller.grooved=yes"), "roller.grooved", "yes", "true or false"),
    "flag string": (*D("roller", "grooved", "true"), "roller.grooved", "'true'"),
    "flag 0": (*S("air.compressible=0"), "air.compressible", "0"),
    "flag vi": (*S("numerics.rigid_vi=on"), "numerics.rigid_vi", "on"),
    "flag fields": (*D("output", "fields", "no"), "output.fields", "no"),
    # integers
    "degree float": (*S("numerics.degree=2.5"), "numerics.degree", "2.5", "integer"),
    "degree 2.0": (*S("numerics.degree=2.0"), "numerics.degree", "2.0", "integer"),
    "degree bool": (*S("numerics.degree=true"), "numerics.degree", "True", "integer"),
    "degree string": (*D("numerics", "degree", "2"), "numerics.degree", "'2'", "integer"),
    "degree too low": (*S("numerics.degree=1"), "numerics.degree", "1", "[2, 4]"),
    "degree too high": (*S("numerics.degree=5"), "numerics.degree", "5", "[2, 4]"),
    "quadrature float": (*S("numerics.quadrature_degree=6.5"), "numerics.quadrature_degree", "6.5"),
    "max_it zero": (*S("numerics.max_it=0"), "numerics.max_it", "0"),
    # strings
    "empty directory": (*S('output.directory=""'), "output.directory", "''"),
    "directory number": (*D("output", "directory", 3), "output.directory", "3"),
    # wrap
    "wrap_start > wrap_end": (*S("roller.wrap_start=4 mm", "roller.wrap_end=3 mm"),
                              "roller.wrap_start", "0.004", "roller.wrap_end", "0.003"),
    "wrap_start = wrap_end": (*S("roller.wrap_start=3 mm", "roller.wrap_end=3 mm"),
                              "roller.wrap_start", "0.003", "roller.wrap_end"),
    "wrap_start past default end": (*S("roller.wrap_start=6 mm"), "roller.wrap_start", "0.006"),
    "wrap_end = length": (*S("roller.wrap_end=7.1 mm"), "roller.wrap_end", "0.0071", "tape.length"),
    "wrap_end = length (SI)": (*S("roller.wrap_end=0.0071"), "roller.wrap_end", "0.0071", "tape.length"),
    "wrap_end > length": (*S("roller.wrap_end=8 mm"), "roller.wrap_end", "0.008", "tape.length"),
    "wrap_end past shorter span": (*S("tape.length=6 mm", "roller.wrap_end=6.5 mm"),
                                   "roller.wrap_end", "0.0065", "0.006"),
    # linear elastic tension
    "tension in the wrong unit": (*S("operation.tension=700"), "operation.tension", "700",
                                  "1.57", "0.05", "22.2 N", "SI"),
    "tension on a thin tape": (*S("operation.tension=30 N", "tape.thickness=3 um",
                                  "tape.youngs_modulus=9 GPa"), "operation.tension", "30",
                               "0.0875", "17.1 N"),
    "tension schedule past 5 %": (*S("analysis.kind=transient", "operation.tension=10 N",
                                     "transient.tension_schedule=0 ms: 1, 1 ms: 3"),
                                  "transient.tension_schedule", "3 x 10 N", "0.0675", "22.2 N"),
    "speed schedule past 50 m/s": (*S("analysis.kind=transient",
                                      "transient.speed_schedule=0 ms: 0, 1 ms: 10"),
                                   "transient.speed_schedule", "10 x 6 m/s", "<= 50 m/s"),
    "speed schedule nan": (*S("transient.speed_schedule=0 ms: nan"), "transient.speed_schedule",
                           "finite"),
    "tension schedule inf": (*S("transient.tension_schedule=0 ms: 1, 1 ms: inf"),
                             "transient.tension_schedule", "finite"),
    # a unit left out: the bound names it, and the hint the units there are
    "film floor without its unit": (*S("air.film_floor=10"), "air.film_floor", "10 m", "<= 1e-06 m",
                                    "bare number is SI", "'nm'"),
    "film floor of microns": (*S("air.film_floor=2 um"), "air.film_floor", "2e-06 m", "<= 1e-06 m"),
    "ambient pressure without its unit": (*S("air.ambient_pressure=101.3"), "air.ambient_pressure",
                                          "101.3 Pa", ">= 1000 Pa", "'kPa'"),
    "ambient pressure in bar as Pa": (*S("air.ambient_pressure=2e7"), "air.ambient_pressure",
                                      "<= 1e+07 Pa"),
    "sigma without its unit": (*S("contact.engagement_height=90"), "contact.engagement_height",
                               "90 m", "<= 1e-05 m"),
    "mean free path without its unit": (*S("air.mean_free_path=63.5"), "air.mean_free_path",
                                        "63.5 m", "<= 1e-05 m"),
    "a 400-digit width": (*D("tape", "width", 10**400), "tape.width", "must be finite"),
    # the translating tape below its wave speed sqrt(T' / rho c)
    "supercritical speed": (*S("operation.tension=0.1 N", "operation.tape_speed=35"),
                            "operation.tape_speed = 35 m/s", "28.3 m/s", "0.1 N", "supercritical"),
    "supercritical on a tension schedule": (
        *S("analysis.kind=transient", "operation.tension=0.2 N", "operation.tape_speed=30",
           "transient.tension_schedule=0 ms: 1, 1 ms: 0.5"),
        "operation.tape_speed = 30 m/s", "t = 0.001 s", "0.5 of the tension", "28.3 m/s",
        "supercritical"),
    # the steady solve's retries (solver.retries)
    "four exit refinements": (*S("numerics.exit_refinements=4"), "numerics.exit_refinements = 4", "[0, 3]"),
    "three path-floor retries": (*S("numerics.path_floor_retries=3"), "numerics.path_floor_retries = 3", "[0, 2]"),
    "negative path-floor retries": (*S("numerics.path_floor_retries=-1"), "numerics.path_floor_retries", "[0, 2]"),
    "path floor of microns": (*S("numerics.path_film_floor=2 um"), "numerics.path_film_floor", "<= 1e-06 m"),
    # a smooth roller has no pattern
    "pattern offset on a smooth roller": (*S("roller.grooved=false", "roller.pattern_offset=1 mm"),
                                          "roller.pattern_offset = 0.001 m", "smooth roller"),
    "groove edge on a smooth roller": (*S("roller.grooved=false", "numerics.h_groove_edge=20 um"),
                                       "numerics.h_groove_edge = 2e-05 m", "smooth roller"),
    # single-land cell
    "cell on a smooth roller": (*S("analysis.domain=single-land", "roller.grooved=false"),
                                "roller.grooved", "single-land", "full-width"),
    "cell with a pattern offset": (*S("analysis.domain=single-land", "roller.pattern_offset=1 mm"),
                                   "roller.pattern_offset", "0.001", "single-land"),
    # the rigid model's VI
    "VI with the asperity law": (*S("numerics.rigid_vi=true", "operation.tape_speed=0"),
                                 "numerics.rigid_vi", "contact.model = 'rigid'", "asperity"),
    "VI with air": (*S("numerics.rigid_vi=true", "contact.model=rigid"), "numerics.rigid_vi",
                    "speed 0", "12 m/s"),
    "VI in time": (*S("numerics.rigid_vi=true", "contact.model=rigid", "operation.tape_speed=0",
                      "analysis.kind=transient"), "numerics.rigid_vi", "transient"),
    # thin shell
    "tape thick against the roller": (*S("tape.thickness=1 mm"), "tape.thickness", "0.001",
                                      "roller.radius / 20", "0.000375", "thin"),
    "thin-shell bound with the radius": (*S("tape.thickness=300 um", "roller.radius=5 mm"),
                                         "tape.thickness", "0.0003", "0.00025"),
    "wrap of more than a turn": (*S("roller.radius=0.5 mm", "tape.thickness=6 um"),
                                 "roller.wrap_end - roller.wrap_start", "0.00355", "7.1 rad", "2 pi"),
    # pattern
    "pattern wider than tape": (*S("roller.land_width=10 mm", "roller.groove_width=5 mm"),
                                "roller.land_width", "roller.groove_width", "0.015", "tape.width"),
    "pattern wider than narrow tape": (*S("tape.width=0.7 mm"), "roller.land_width", "0.0008",
                                       "0.0007"),
    "pattern_offset = width": (*S("roller.pattern_offset=12.7 mm"), "roller.pattern_offset", "0.0127",
                               "tape.width"),
    "pattern_offset > width": (*S("roller.pattern_offset=20 mm"), "roller.pattern_offset", "0.02"),
    "pattern_offset < 0": (*S("roller.pattern_offset=-1 um"), "roller.pattern_offset", "-1e-06", ">= 0"),
    # malformed --set
    "--set without =": (*S("tape.thickness"), "tape.thickness", "table.key=value"),
    "--set without .": (*S("thickness=7 um"), "thickness=7 um", "table.key=value"),
    "--set dot only in value": (*S("thickness=7.1 um"), "thickness=7.1 um", "table.key=value"),
    "--set empty": (*S(""), "table.key=value"),
    "--set no key": (*S("=5"), "=5", "table.key=value"),
}


@pytest.mark.parametrize("data, overrides, fragments",
                         [(d, o, f) for d, o, *f in ERROR_CASES.values()], ids=list(ERROR_CASES))
def test_refused_with_key_and_value(data, overrides, fragments):
    assert_refused(data, overrides, *fragments)


def test_scene_error_is_a_value_error():
    assert issubclass(SceneError, ValueError)


@pytest.mark.parametrize("overrides", [
    ["operation.tension=0.1 N", "operation.tape_speed=28 m/s"],  # c = 28.3 m/s
    ["analysis.kind=transient", "operation.tension=0.2 N", "operation.tape_speed=30",
     "transient.speed_schedule=0 ms: 0, 1 ms: 1", "transient.tension_schedule=0 ms: 0, 1 ms: 1"],
    ["analysis.kind=transient", "transient.tension_schedule=0 ms: 0, 1 ms: 1",
     "transient.speed_schedule=0 ms: 0, 1 ms: 0, 2 ms: 1"],  # no tension at rest
])
def test_a_subcritical_tape_is_accepted(overrides):
    """Below the wave speed sqrt(T' / rho c), at every point of a transient's schedules."""
    load_scene(None, overrides)


@pytest.mark.parametrize("text, si", [("50 μm", 50e-6), ("50 µm", 50e-6)])
def test_greek_mu_is_the_micro_sign(text, si):
    assert load_scene(None, [f"roller.land_width={text}"]).roller.land_width == si


def test_a_steady_scene_ignores_the_tension_schedule():
    """The schedule is the transient run's; a steady scene does not apply it."""
    scene = load_scene(None, ["operation.tension=10 N", "transient.tension_schedule=0 ms: 1, 1 ms: 3"])
    assert scene.operation.tension == 10.0


def test_thin_shell_bound_itself_is_accepted():
    """R / c = 20 exactly (a 250 um web on a 5 mm roller) is a thin shell still."""
    scene = load_scene(None, ["tape.thickness=250 um", "roller.radius=5 mm"])
    assert scene.roller.radius / scene.tape.thickness == pytest.approx(20.0)


def test_smooth_roller_skips_pattern_width_check():
    s = load_scene(None, ["roller.grooved=false", "tape.width=0.7 mm"])
    assert s.roller.grooved is False and s.tape.width == 0.7e-3


def test_missing_scene_file(tmp_path):
    path = tmp_path / "no_such_scene.toml"
    with pytest.raises(SceneError, match="does not exist") as err:
        load_scene(path)
    assert str(path) in str(err.value)


@pytest.mark.parametrize("what, words", [("directory", ["cannot be read (a directory)"]),
                                         ("binary", ["cannot be read", "utf-8"])])
def test_unreadable_scene_file(tmp_path, what, words):
    """A directory or a file that is not text given as the scene: SceneError (exit 2), not an
    OSError traceback (a directory was exit status 4)."""
    path = tmp_path / "scene.toml"
    if what == "directory":
        path.mkdir()
    else:
        path.write_bytes(b"\xd0\xff\x00 thickness")
    with pytest.raises(SceneError) as err:
        load_scene(path)
    for word in [str(path), "a TOML file is expected", *words]:
        assert word in str(err.value)


@pytest.mark.parametrize("text", ["[tape\nthickness = 1\n", "[tape]\nthickness = 7 um\n",
                                  "[tape]\nthickness =\n", "[tape]\nthickness = 1\nthickness = 2\n"],
                         ids=["unclosed table", "unquoted unit", "no value", "duplicate key"])
def test_invalid_toml(tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(SceneError, match="not valid TOML") as err:
        load_scene(path)
    assert str(path) in str(err.value)


@pytest.mark.parametrize("text, fragments", [
    ('[tape]\nthickness = "7 GPa"\n', ("tape.thickness", "7 GPa")),
    ("[tape]\ncolour = 1\n", ("tape.colour",)),
    ("[belt]\nwidth = 1\n", ("belt",)),
    ('[contact]\nmodel = "elastic"\n', ("contact.model", "elastic")),
], ids=["unit", "key", "table", "choice"])
def test_errors_from_a_file(tmp_path, text, fragments):
    path = tmp_path / "scene.toml"
    path.write_text(text)
    with pytest.raises(SceneError) as err:
        load_scene(path)
    assert all(f in str(err.value) for f in fragments), str(err.value)


# ---------------------------------------------------------------- loading files

def test_load_file_with_units_and_bare_numbers(tmp_path):
    path = tmp_path / "scene.toml"
    path.write_text('# Table 4.2 tape\n'
                    '[tape]\nyoungs_modulus = "9 GPa"\npoisson_ratio = 0.3\ndensity = 3000\n'
                    'thickness = "6.4 µm"\nwidth = 12.7e-3\nlength = "7.23 mm"\n'
                    '[roller]\nradius = "7.615 mm"\nland_width = "50 um"\ngroove_width = "450 um"\n'
                    '[operation]\ntension = "0.5 N"\ntape_speed = "2 m/s"\n'
                    '[analysis]\ndomain = "single-land"\n', encoding="utf-8")
    for p in (path, str(path)):
        s = load_scene(p)
        assert (s.tape.youngs_modulus, s.tape.poisson_ratio, s.tape.density) == (9e9, 0.3, 3000.0)
        assert (s.tape.thickness, s.tape.width, s.tape.length) == (6.4e-6, 12.7e-3, 7.23e-3)
        assert (s.roller.radius, s.roller.land_width, s.roller.groove_width) == (7.615e-3, 50e-6, 450e-6)
        assert (s.operation.tension, s.operation.tape_speed, s.roller_speed) == (0.5, 2.0, 2.0)
        assert s.analysis.domain == "single-land"
        assert s.air == Scene().air and s.numerics == Scene().numerics  # untouched tables: defaults


@pytest.mark.parametrize("bom", [b"", b"\xef\xbb\xbf"])
def test_scene_file_is_utf8_whatever_the_locale_with_or_without_a_bom(tmp_path, bom):
    """TOML is UTF-8: "µm" reads under any locale, and a byte-order mark (Windows editors write
    one) was 'not valid TOML: Invalid statement (at line 1, column 1)'."""
    import subprocess
    import sys
    path = tmp_path / "scene.toml"
    path.write_bytes(bom + '[tape]\nthickness = "6.4 µm"\n'.encode("utf-8"))
    assert load_scene(path).tape.thickness == 6.4e-6
    code = ("import sys; from solver.scene import load_scene; "
            f"sys.exit(0 if load_scene({str(path)!r}).tape.thickness == 6.4e-6 else 1)")
    env = {"LC_ALL": "C", "LANG": "C", "PYTHONUTF8": "0", "PYTHONCOERCECLOCALE": "0",
           "PYTHONPATH": str(Path(__file__).resolve().parents[1]), "PATH": "/usr/bin:/bin"}
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_empty_file_is_the_default_scene(tmp_path):
    path = tmp_path / "empty.toml"
    path.write_text("# nothing\n")
    assert load_scene(path) == load_scene() == Scene()


# ---------------------------------------------------------------- to_dict and derived values

@pytest.mark.parametrize("overrides", [[], ["roller.land_width=50 um", "tape.youngs_modulus=9 GPa",
                                            "operation.roller_speed=3 m/s", "roller.pattern_offset=1 mm"]],
                         ids=["default", "with units"])
def test_to_dict_is_complete_si_and_json(overrides):
    s = load_scene(None, overrides)
    d = s.to_dict()
    assert list(d) == list(TABLES)
    for table, cls in TABLES.items():
        assert set(d[table]) == {f.name for f in fields(cls)}
        for f in fields(cls):
            value = d[table][f.name]
            assert value == getattr(getattr(s, table), f.name)
            kind = f.metadata.get("kind")
            if kind == "number":
                assert value is None and f.metadata["optional"] or type(value) is float
                assert value is None or math.isfinite(value)
            elif kind == "int":
                assert type(value) is int
            elif kind == "bool":
                assert type(value) is bool
            else:
                assert type(value) is str
    assert d["roller"]["wrap_start"] is not None and d["roller"]["wrap_end"] is not None
    assert json.loads(json.dumps(d)) == d
    if overrides:
        assert d["roller"]["land_width"] == 50e-6 and d["tape"]["youngs_modulus"] == 9e9
        assert d["operation"]["roller_speed"] == 3.0 and d["roller"]["pattern_offset"] == 1e-3


def test_to_dict_round_trips_through_build_scene():
    s = load_scene(None, ["contact.model=rigid", "roller.land_width=137 um"])
    assert build_scene(json.loads(json.dumps(s.to_dict()))) == s


DERIVED = [
    ([], 0.7, 7.5e-3, 12.7e-3),
    (["operation.tension=0.5 N", "roller.radius=7.615 mm"], 0.5, 7.615e-3, 12.7e-3),
    (["operation.tension=900 mN", "tape.width=6.35 mm"], 0.9, 7.5e-3, 6.35e-3),
]


@pytest.mark.parametrize("overrides, T, R, Ly", DERIVED, ids=["Table 4.1", "Table 4.2", "narrow"])
def test_belt_wrap_pressure_and_tension_per_width(overrides, T, R, Ly):
    s = load_scene(None, overrides)
    assert s.belt_wrap_pressure == pytest.approx(T / (R * Ly), rel=1e-14)
    assert s.tension_per_width == pytest.approx(T / Ly, rel=1e-14)


def test_default_belt_wrap_pressure_value():
    assert load_scene().belt_wrap_pressure == pytest.approx(7349.08, rel=1e-5)  # 0.7 / (7.5 mm 12.7 mm)
    assert load_scene().tension_per_width == pytest.approx(55.118, rel=1e-4)


def test_plate_properties():
    t = load_scene().tape
    assert t.bending_rigidity == pytest.approx(5e9 * 7e-6**3 / (12 * (1 - 0.09)), rel=1e-14)
    assert t.mass_per_area == pytest.approx(1400 * 7e-6, rel=1e-14)


# ---------------------------------------------------------------- the scene files in runs/

TABLE_4_2_TAPE = dict(E=9e9, nu=0.3, rho=3000.0, c=6.4e-6, Ly=12.7e-3, Lx=7.23e-3)
TABLE_4_1_TAPE = dict(E=5e9, nu=0.3, rho=1400.0, c=7e-6, Ly=12.7e-3, Lx=7.1e-3)
RUN_EXPECTED = {
    "ch4_full_width_300_500": (TABLE_4_1_TAPE, 7.5e-3, 300e-6, 500e-6, 0.7, 6.0, "full-width", "asperity"),
    "ch4_full_width_500_300": (TABLE_4_1_TAPE, 7.5e-3, 500e-6, 300e-6, 0.7, 6.0, "full-width", "asperity"),
    "ch4_full_width_250_250": (TABLE_4_1_TAPE, 7.5e-3, 250e-6, 250e-6, 0.7, 6.0, "full-width", "asperity"),
    "ch4_single_land_50_50": (TABLE_4_2_TAPE, 7.615e-3, 50e-6, 50e-6, 0.5, 2.0, "single-land", "asperity"),
    "ch4_single_land_50_450": (TABLE_4_2_TAPE, 7.615e-3, 50e-6, 450e-6, 0.5, 2.0, "single-land", "asperity"),
    "ch4_single_land_600_50": (TABLE_4_2_TAPE, 7.615e-3, 600e-6, 50e-6, 0.5, 2.0, "single-land", "asperity"),
    "ch5_dry_experimental_roller": (TABLE_4_2_TAPE, 7.615e-3, 137e-6, 245e-6, 0.5, 0.0, "full-width", "rigid"),
}


def test_runs_has_the_scene_files():
    assert {p.stem for p in RUN_FILES} >= set(RUN_EXPECTED)


@pytest.mark.parametrize("path", RUN_FILES, ids=[p.name for p in RUN_FILES])
def test_run_file_loads_and_validates(path):
    scene = load_scene(path)
    assert isinstance(scene, Scene)
    json.dumps(scene.to_dict())
    assert build_scene(tomllib.loads(path.read_text(encoding="utf-8"))) == scene


@pytest.mark.parametrize("path", RUN_FILES, ids=[p.name for p in RUN_FILES])
def test_run_file_cites_source_and_writes_units(path):
    text = path.read_text(encoding="utf-8")
    header = text.split("\n[", 1)[0]
    assert header.startswith("#") and "Source:" in header and ("Table" in header or "Sec." in header)
    raw = tomllib.loads(text)
    for table, key, quantity in dimensional_fields():
        if key in raw.get(table, {}):
            assert isinstance(raw[table][key], str), f"{table}.{key} should be written with a unit"


@pytest.mark.parametrize("name", list(RUN_EXPECTED))
def test_run_file_values(name):
    tape, R, LL, LG, T, V, domain, model = RUN_EXPECTED[name]
    s = load_scene(RUNS / f"{name}.toml")
    t = s.tape
    assert (t.youngs_modulus, t.poisson_ratio, t.density, t.thickness, t.width, t.length) == tuple(tape.values())
    assert (s.roller.radius, s.roller.land_width, s.roller.groove_width, s.roller.grooved) == (R, LL, LG, True)
    assert (s.operation.tension, s.operation.tape_speed, s.roller_speed) == (T, V, V)
    assert (s.analysis.domain, s.analysis.kind, s.contact.model) == (domain, "steady", model)
    assert s.output.directory == f"results/{name}"


def test_default_run_file_is_the_default_scene():
    d = load_scene(RUNS / "ch4_full_width_300_500.toml").to_dict()
    default = load_scene().to_dict()
    assert d.pop("output") == {"directory": "results/ch4_full_width_300_500", "fields": True}
    default.pop("output")
    assert d == default


def test_run_file_writes_every_key_of_the_default_scene():
    """Written out in full: every key except the five whose default is "not set"."""
    raw = tomllib.loads((RUNS / "ch4_full_width_300_500.toml").read_text(encoding="utf-8"))
    unset = {"roller.pattern_offset", "operation.roller_speed", "numerics.h_wrap_exit",
             "numerics.h_groove_edge", "numerics.growth_x"}
    for table, cls in TABLES.items():
        assert set(raw[table]) == {f.name for f in fields(cls)} - {k.split(".")[1] for k in unset
                                                                    if k.startswith(table + ".")}
