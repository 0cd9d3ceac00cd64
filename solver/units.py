"""Physical quantities in scene files: SI numbers, or strings with an explicit unit.

Everything inside groovefoil is SI. A scene value may be a bare number (taken as SI) or a
string such as ``"300 um"``, ``"9 GPa"``, ``"0.7 N"``, ``"6 m/s"``; the unit must belong to
the quantity the key expects, otherwise the value is refused with the key's name.
"""
from __future__ import annotations

import math
import re
from decimal import Decimal

# quantity -> {unit spelling: factor to SI}
UNITS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "µm": 1e-6, "micron": 1e-6,
               "nm": 1e-9},
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "GPa": 1e9, "bar": 1e5},
    "force": {"N": 1.0, "mN": 1e-3},
    "speed": {"m/s": 1.0, "mm/s": 1e-3},
    "density": {"kg/m^3": 1.0, "kg/m3": 1.0, "g/cm^3": 1e3, "g/cm3": 1e3},
    "viscosity": {"Pa s": 1.0, "Pa*s": 1.0, "Pa.s": 1.0, "mPa s": 1e-3},
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9},
    "rate": {"1/s": 1.0, "1/ms": 1e3},
    "dimensionless": {"": 1.0},
}
SI_UNIT = {"length": "m", "pressure": "Pa", "force": "N", "speed": "m/s",
           "density": "kg/m^3", "viscosity": "Pa s", "time": "s", "rate": "1/s", "dimensionless": ""}

_NUMBER_UNIT = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


def to_si(key: str, value, quantity: str) -> float:
    """Return ``value`` in SI units of ``quantity``; raise ValueError naming ``key``."""
    if isinstance(value, bool):
        raise ValueError(f"{key} = {value!r}: expected a number or a string with a unit of "
                         f"{quantity} ({', '.join(u for u in UNITS[quantity] if u)})")
    if isinstance(value, (int, float)):
        try:
            out = float(value)
        except OverflowError:
            raise ValueError(f"{key} = {value!r}: must be finite") from None
    elif isinstance(value, str):
        match = _NUMBER_UNIT.match(value)
        if not match:
            raise ValueError(f"{key} = {value!r}: not a number with a unit")
        number, unit = match.groups()
        unit = unit.replace("\u03bc", "\u00b5")  # Greek mu, as many keyboards type it: the micro sign
        table = UNITS[quantity]
        if unit not in table:
            allowed = ", ".join(repr(u) for u in table if u) or "no unit"
            raise ValueError(f"{key} = {value!r}: unit {unit!r} is not a unit of {quantity}; "
                             f"allowed: {allowed}")
        # Decimal product, then one rounding: "7.1 mm" == 7.1e-3 exactly (a float product
        # gives 0.007099999999999999, which slips past checks such as wrap_end < length).
        out = float(Decimal(number) * Decimal(repr(table[unit])))
    else:
        raise ValueError(f"{key} = {value!r}: expected a number or a string with a unit")
    if not math.isfinite(out):
        raise ValueError(f"{key} = {value!r}: must be finite")
    return out
