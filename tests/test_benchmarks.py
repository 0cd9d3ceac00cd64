"""The work-precision benchmark's reference and error arithmetic (runs/benchmarks/work_precision.py)."""
import importlib.util
import math
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "runs" / "benchmarks" / "work_precision.py"
spec = importlib.util.spec_from_file_location("work_precision", SCRIPT)
wp = importlib.util.module_from_spec(spec)
spec.loader.exec_module(wp)


@pytest.mark.parametrize("order", [1.0, 1.47, 2.0, 4.0])
def test_richardson_recovers_order_and_limit(order):
    limit, c, r = 0.35, 0.02, 2 ** 0.5
    values = [limit + c * h**order for h in (1.0, 1 / r, 0.5)]
    got_order, extrapolated = wp.richardson(values, r)
    assert got_order == pytest.approx(order, rel=1e-9)
    assert extrapolated == pytest.approx(limit, rel=1e-9)


@pytest.mark.parametrize("values", [[1.0, 1.1, 1.05], [1.0, 1.0, 1.0], [1.0, 1.5, 1.51]])
def test_richardson_outside_the_asymptotic_range_keeps_the_finest(values):
    order, extrapolated = wp.richardson(values, 2 ** 0.5)
    assert extrapolated == values[-1]
    assert math.isnan(order) or not 0.5 <= order <= 8


def _summary(traction, forces):
    return {"traction_ratio": traction, "flying_height_m": 2.6e-6,
            "air_overpressure_over_bwp_centre": 1.09,
            "lands": [{"contact_force_N": f} for f in forces]}


def test_errors_relative_per_figure_and_land_loads_against_the_largest():
    ref = {"traction_ratio": 0.35, "flying_height_m": 2.6e-6, "air_overpressure_over_bwp_centre": 1.09,
           "lands": [1.0, 2.0, 4.0]}
    err = wp.errors(_summary(0.357, [1.0, 2.2, 4.0]), ref)
    assert err["traction_ratio"] == pytest.approx(0.02)
    assert err["flying_height_m"] == 0.0
    assert err["land_contact_force"] == pytest.approx(0.2 / 4.0)
    assert err["max"] == pytest.approx(0.05)


def test_reference_uncertainty_counts_against_the_budget():
    """Where the finest level stands for the limit, its change from the level before is its
    uncertainty and is added to every setting's error; an extrapolated figure adds none."""
    ref = {"traction_ratio": 0.35, "flying_height_m": 2.6e-6, "air_overpressure_over_bwp_centre": 1.09,
           "lands": [1.0, 2.0, 4.0],
           "how": {"traction_ratio": "finest level (order -1.84: not asymptotic)",
                   "flying_height_m": "Richardson, order 1.50",
                   "air_overpressure_over_bwp_centre": "finest level (order nan: not asymptotic)"}}
    second = _summary(0.3507, [1.0, 2.0, 4.02])
    second["flying_height_m"] = 2.61e-6
    ref["uncertainty"] = wp.uncertainty(second, ref)
    assert ref["uncertainty"]["traction_ratio"] == pytest.approx(0.002)
    assert ref["uncertainty"]["flying_height_m"] == 0.0
    assert ref["uncertainty"]["land_contact_force"] == pytest.approx(0.005)
    err = wp.errors(_summary(0.3532, [1.0, 2.0, 4.0]), ref)   # traction 0.91 % off
    assert err["max"] < wp.BUDGET < wp.bound(err, ref) == pytest.approx(0.00914 + 0.002, rel=1e-3)


def test_every_setting_has_a_unique_name_and_valid_overrides():
    from solver.scene import load_scene
    base = load_scene(None, []).numerics
    sizes = {k: getattr(base, k) for k in wp.SIZES}
    names = [name for name, _, _ in wp.settings(sizes)]
    assert len(names) == len(set(names)) and names[0] == "default"
    for name, overrides, _ in wp.settings(sizes):
        load_scene(None, overrides)  # raises SceneError on a bad override
