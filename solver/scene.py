"""Scene parameters: one typed, validated dataclass per concept, read from TOML.

A scene file has the tables ``[tape] [roller] [operation] [air] [contact] [analysis]
[numerics] [transient] [output]``; each maps one to one onto a dataclass below. Values are SI numbers or
strings with a unit (see :mod:`solver.units`). ``--set table.key=value`` overrides apply on top.
Unknown tables or keys, wrong units and out-of-range values raise :class:`SceneError`, whose
message names the key, its value and what is allowed.

Defaults are the Ch. 4 full-width scene of the source text (Table 4.1, (2LL, 2LG) = (300, 500) um,
T = 0.7 N, 6 m/s). Wrap tangency points, which the text does not give, default to a quarter and
three quarters of the span: ``wrap_start = length / 4``, ``wrap_end = 3 length / 4``.
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from solver.units import SI_UNIT, UNITS, to_si


class SceneError(ValueError):
    """A scene value that is unknown, malformed or out of range."""


def _q(default, quantity: str = "dimensionless", *, gt=None, ge=None, lt=None, le=None,
       optional: bool = False, doc: str = ""):
    """A numeric parameter with its quantity (for units) and bounds."""
    return field(default=default, metadata=dict(kind="number", quantity=quantity, gt=gt, ge=ge,
                                                lt=lt, le=le, optional=optional, doc=doc))


def _choice(default: str, choices: tuple[str, ...], doc: str = ""):
    return field(default=default, metadata=dict(kind="choice", choices=choices, doc=doc))


def _flag(default: bool, doc: str = ""):
    return field(default=default, metadata=dict(kind="bool", doc=doc))


def _schedule(doc: str = ""):
    """A piecewise-linear schedule written "t0: f0, t1: f1, ..." (times with a unit or in s,
    fractions of the scene's value); "" = none (the scene's value from t = 0)."""
    return field(default="", metadata=dict(kind="schedule", doc=doc))


def parse_schedule(name: str, text: str) -> tuple[tuple[float, float], ...]:
    """The (time [s], fraction) points of a schedule string; () for "". Raises SceneError."""
    if not text.strip():
        return ()
    points = []
    for item in text.split(","):
        if ":" not in item:
            raise SceneError(f"{name} = {text!r}: expected 'time: fraction, ...' (e.g. '0 ms: 0, "
                             f"1 ms: 1'), got {item.strip()!r}")
        t, f = item.split(":", 1)
        try:
            points.append((to_si(name, _number_or_text(t), "time"), float(f)))
        except ValueError as err:
            raise SceneError(f"{name} = {text!r}: {err}") from None
    times = [t for t, _ in points]
    if times[0] < 0 or any(b <= a for a, b in zip(times, times[1:])):
        raise SceneError(f"{name} = {text!r}: times must start at >= 0 s and increase")
    if not all(math.isfinite(f) and f >= 0 for _, f in points):
        raise SceneError(f"{name} = {text!r}: fractions must be finite and >= 0")
    return tuple(points)


def schedule_value(points: tuple[tuple[float, float], ...], t: float) -> float:
    """Piecewise-linear schedule at time t [s]: 1 without points, constant outside them."""
    if not points:
        return 1.0
    times, values = zip(*points)
    return float(np.interp(t, times, values))


def _number_or_text(text: str):
    try:
        return float(text)
    except ValueError:
        return text.strip()


def _int(default: int, *, ge: int = 1, le: int | None = None, doc: str = ""):
    return field(default=default, metadata=dict(kind="int", ge=ge, le=le, doc=doc))


def _check_number(name: str, value, meta) -> float | None:
    if value is None and meta["optional"]:
        return None
    bare = isinstance(value, (int, float))
    try:
        value = to_si(name, value, meta["quantity"])
    except ValueError as err:
        raise SceneError(str(err)) from None
    unit = SI_UNIT[meta["quantity"]]
    shown = f"{name} = {value:g}{' ' + unit if unit else ''}"
    others = ", ".join(repr(u) for u in UNITS[meta["quantity"]] if u != unit)
    hint = f" (a bare number is SI, {unit}; for another unit write it: {others})" \
        if bare and unit and value else ""
    for op, bound, ok in (("> ", meta["gt"], lambda v, b: v > b), (">= ", meta["ge"], lambda v, b: v >= b),
                          ("< ", meta["lt"], lambda v, b: v < b), ("<= ", meta["le"], lambda v, b: v <= b)):
        if bound is not None and not ok(value, bound):
            raise SceneError(f"{shown} is out of range: must be {op}{bound:g}"
                             f"{' ' + unit if unit else ''}{hint}")
    return value


class _Params:
    """Validation and conversion shared by the parameter dataclasses."""

    table = ""

    def __post_init__(self):
        for f in fields(self):
            name, meta, value = f"{self.table}.{f.name}", f.metadata, getattr(self, f.name)
            kind = meta.get("kind")
            if kind == "number":
                value = _check_number(name, value, meta)
            elif kind == "choice" and value not in meta["choices"]:
                raise SceneError(f"{name} = {value!r} is not allowed: choose one of "
                                 + ", ".join(repr(c) for c in meta["choices"]))
            elif kind == "str" and not (isinstance(value, str) and value):
                raise SceneError(f"{name} = {value!r}: must be a non-empty string")
            elif kind == "schedule":
                if not isinstance(value, str):
                    raise SceneError(f"{name} = {value!r}: must be a string 'time: fraction, ...'")
                parse_schedule(name, value)
            elif kind == "bool" and not isinstance(value, bool):
                raise SceneError(f"{name} = {value!r}: must be true or false")
            elif kind == "int":
                if isinstance(value, bool) or not isinstance(value, int):
                    raise SceneError(f"{name} = {value!r}: must be an integer")
                if value < meta["ge"] or (meta["le"] is not None and value > meta["le"]):
                    raise SceneError(f"{name} = {value} is out of range: must be in "
                                     f"[{meta['ge']}, {meta['le']}]")
            object.__setattr__(self, f.name, value)
        self.check()

    def check(self):
        """Cross-field checks of one table (override)."""


@dataclass(frozen=True)
class Tape(_Params):
    """The tape (or web): an isotropic Kirchhoff shell."""
    table = "tape"
    youngs_modulus: float = _q(5e9, "pressure", gt=0, doc="E [Pa]")
    poisson_ratio: float = _q(0.3, gt=-1.0, lt=0.5, doc="nu [-]")
    density: float = _q(1400.0, "density", gt=0, doc="rho [kg/m^3]")
    thickness: float = _q(7e-6, "length", gt=0, doc="c [m]")
    width: float = _q(12.7e-3, "length", gt=0, doc="Ly [m]")
    length: float = _q(7.1e-3, "length", gt=0, doc="Lx, span between the simple supports [m]")

    @property
    def bending_rigidity(self) -> float:
        """D = E c^3 / (12 (1 - nu^2)) [N m]."""
        return self.youngs_modulus * self.thickness**3 / (12 * (1 - self.poisson_ratio**2))

    @property
    def mass_per_area(self) -> float:
        """rhoA = rho c [kg/m^2]."""
        return self.density * self.thickness


@dataclass(frozen=True)
class Roller(_Params):
    """The grooved roller: radius, land/groove pattern (full widths 2LL, 2LG) and wrap."""
    table = "roller"
    radius: float = _q(7.5e-3, "length", gt=0, doc="R [m]")
    land_width: float = _q(300e-6, "length", gt=0, doc="2LL [m]")
    groove_width: float = _q(500e-6, "length", gt=0, doc="2LG [m]")
    grooved: bool = _flag(True, "false: a smooth roller (one land over the full width)")
    pattern_offset: float | None = _q(None, "length", ge=0, optional=True,
                                      doc="y of one land centre [m]; default: symmetric about Ly/2")
    wrap_start: float | None = _q(None, "length", gt=0, optional=True, doc="L1 [m]; default Lx/4")
    wrap_end: float | None = _q(None, "length", gt=0, optional=True, doc="L2 [m]; default 3Lx/4")


MAX_SPEED = 50.0  # [m/s], for the tape and the roller, a transient schedule's peak included
# [m]: the bounds that catch a length given without its unit (bare numbers are SI: 10 is 10 m)
MAX_FILM_FLOOR = 1e-6      # a third of the default scene's flying height
MAX_MICRO_LENGTH = 10e-6   # the mean free path (6.4 um at the lowest ambient pressure, 1 kPa), sigma


@dataclass(frozen=True)
class Operation(_Params):
    """Tension and speeds."""
    table = "operation"
    tension: float = _q(0.7, "force", gt=0, doc="T [N]")
    tape_speed: float = _q(6.0, "speed", ge=0, le=MAX_SPEED, doc="Vt [m/s]")
    roller_speed: float | None = _q(None, "speed", ge=0, le=MAX_SPEED, optional=True,
                                    doc="Vr [m/s]; default = tape_speed (no slip)")


@dataclass(frozen=True)
class Air(_Params):
    """The air film: compressible Reynolds equation with first-order slip."""
    table = "air"
    viscosity: float = _q(1.81e-5, "viscosity", gt=0, doc="mu [Pa s]")
    mean_free_path: float = _q(6.35e-8, "length", ge=0, le=MAX_MICRO_LENGTH,
                               doc="lam_a at ambient pressure [m]")
    ambient_pressure: float = _q(101.3e3, "pressure", ge=1e3, le=1e7, doc="pa [Pa]")
    slip: str = _choice("pressure-dependent", ("pressure-dependent", "ambient", "none"))
    compressible: bool = _flag(True)
    film_floor: float = _q(10e-9, "length", gt=0, le=MAX_FILM_FLOOR,
                           doc="floor of the film thickness in the Reynolds coefficients [m]")


@dataclass(frozen=True)
class Contact(_Params):
    """Tape-land contact: asperity law pc = P0 (1 - h/sigma)^2 for h < sigma, or rigid h >= 0."""
    table = "contact"
    model: str = _choice("asperity", ("asperity", "rigid"))
    compliance: float = _q(1e5, "pressure", gt=0, doc="P0 [Pa]")
    engagement_height: float = _q(90e-9, "length", gt=0, le=MAX_MICRO_LENGTH, doc="sigma [m]")


@dataclass(frozen=True)
class Analysis(_Params):
    table = "analysis"
    domain: str = _choice("full-width", ("full-width", "single-land"))
    kind: str = _choice("steady", ("steady", "transient"))
    hoop_stiffness: bool = _flag(True, "false: drop the shell's hoop stiffness Ds (the classical "
                                       "foil-bearing limit, for verification)")


@dataclass(frozen=True)
class Numerics(_Params):
    """Discretisation and solver settings (mesh sizes in metres)."""
    table = "numerics"
    # The defaults are the work-precision front's pick for the default scene: the cheapest
    # setting within 1 % on every summary figure (runs/recorded/work_precision_default/).
    h_land_edge: float = _q(5e-6, "length", gt=0, doc="cell size across a land edge")
    h_groove_edge: float | None = _q(None, "length", gt=0, optional=True,
                                     doc="cell size on the groove side of a land edge (and at a "
                                     "tape edge over a groove); default h_land_edge. The tape's "
                                     "bending length over a groove, sqrt(D / (T/W)), is several "
                                     "times its contact length on a land, (D / k_c)^(1/4)")
    h_land: float = _q(40e-6, "length", gt=0, doc="largest cell across a land")
    h_groove: float = _q(100e-6, "length", gt=0, doc="largest cell across a groove")
    h_wrap_line: float = _q(25e-6, "length", gt=0, doc="cell size along x at the wrap lines")
    h_wrap_exit: float | None = _q(None, "length", gt=0, optional=True,
                                   doc="cell size along x at the wrap exit line L2, where the air "
                                   "pressure spikes; default h_wrap_line, a quarter of it for "
                                   "analysis.kind = 'transient' (solver.mesh.wrap_exit_size)")
    h_wrap: float = _q(400e-6, "length", gt=0, doc="largest cell along x inside the wrap")
    h_free: float = _q(400e-6, "length", gt=0, doc="largest cell along x outside the wrap")
    growth: float = _q(1.5, ge=1.0, le=2.0, doc="largest ratio of neighbouring cell sizes")
    growth_x: float | None = _q(None, ge=1.0, le=2.0, optional=True,
                                doc="the same along x alone; default growth, at most 1.3 for "
                                "analysis.kind = 'transient' (solver.mesh.x_growth)")
    degree: int = _int(2, ge=2, le=4, doc="Lagrange degree of the deflection (C0 interior penalty)")
    pressure_degree: int = _int(2, ge=1, le=3, doc="Lagrange degree of the air pressure (Q1 "
                                "converges at first order only: runs/recorded/refinement_default_q*.txt)")
    penalty: float = _q(8.0, gt=0, doc="C0-IP penalty factor: alpha = penalty p (p - 1) / 2 (times D/h) at deflection degree p, penalty itself at the default 2")
    quadrature_degree: int = _int(6, ge=2, le=12, doc="quadrature for the nonlinear terms")
    coarse_mesh: str = _choice("auto", ("auto", "on", "off"),
                               doc="mesh sequencing (solver.sequencing): the continuation runs on a "
                               "mesh with every size doubled (and growth at least "
                               "solver.sequencing.COARSE_GROWTH) and Newton finishes on this one from "
                               "its state; auto: on where this mesh has at least "
                               "solver.sequencing.MIN_CELLS cells")
    rtol: float = _q(1e-9, gt=0, lt=1, doc="SNES relative residual tolerance")
    max_it: int = _int(50, ge=1, le=1000, doc="SNES iterations per solve")
    jacobian_reuse: float = _q(1e-2, ge=0, lt=1, doc="a Newton step that cuts the residual norm "
                               "by at least 1 / this makes the next steps reuse its Jacobian's "
                               "factorisation while each cuts it by 10 (solver.nonlinear, "
                               "REUSE_KEEP; in a transient run within each time step); 0: a "
                               "new Jacobian at every step")
    path_film_floor: float = _q(10e-9, "length", gt=0, le=MAX_FILM_FLOOR,
                                doc="film floor the speed and compliance paths run at where "
                                "air.film_floor is thinner; the floor then comes down to the "
                                "scene's at full speed (solver.continuation). A thicker one can "
                                "reach softer asperities: README, stress test")
    exit_refinements: int = _int(1, ge=0, le=3, doc="a steady solve whose speed or compliance "
                                 "path gives up (or ends below vacuum at the wrap exit) is solved "
                                 "again from rest on a mesh with half the wrap exit's cells, up to "
                                 "this many times (solver.pipeline.solve_steady); 0: never")
    path_floor_retries: int = _int(1, ge=0, le=2, doc="a steady solve whose compliance path "
                                   "gives up (after any exit refinements) is solved again from rest "
                                   "on the scene's own mesh with the paths at a film floor 4 times "
                                   "the larger of numerics.path_film_floor and air.film_floor, then "
                                   "4 times that, up to this many times "
                                   "(solver.pipeline.solve_steady); 0: never")
    rigid_vi: bool = _flag(False, "rigid contact: finish the penalty continuation with the SNES VI "
                                  "(exact h >= 0 at the nodes; may cycle on contact patches)")


@dataclass(frozen=True)
class Transient(_Params):
    """Settings of a transient run (``analysis.kind = "transient"``, :mod:`solver.transient`):
    PETSc TS (generalized-alpha, adaptive) from rest or a checkpoint up to a steady state or the
    final time. Method options go to PETSc under the prefix ``transient_``."""
    table = "transient"
    final_time: float = _q(20e-3, "time", gt=0, doc="stop here if not steady before [s]")
    steady_tolerance: float = _q(1.0, "rate", ge=0, doc="steady when max|du/dt| / max|u| of the "
                                 "scaled unknowns falls below this [1/s]; 0: run to final_time")
    dt_initial: float = _q(10e-9, "time", gt=0, doc="first time step [s]")
    dt_min: float = _q(1e-12, "time", gt=0, doc="smallest time step the adaptivity may take [s]")
    dt_max: float = _q(100e-6, "time", gt=0, doc="largest time step [s]")
    output_interval: float = _q(100e-6, "time", gt=0, doc="fields to the XDMF time series every "
                                "this much simulated time (the first step at or past it) [s]")
    checkpoint_interval: float = _q(1e-3, "time", gt=0, doc="checkpoint every this much "
                                    "simulated time, and at the end [s]")
    speed_schedule: str = _schedule("fraction of the scene's speeds over time, e.g. '0 ms: 0, "
                                    "1 ms: 1' (linear between points, constant after the last)")
    tension_schedule: str = _schedule("fraction of the scene's tension over time")
    initial_state: str = field(default="rest", metadata=dict(
        kind="str", doc='"rest" (w = 0, w_t = 0, p = pa), "dry" (the static dry contact at '
                   'speed 0, w_t = 0, p = pa) or the path of a checkpoint .npz'))

    @property
    def checkpoint(self) -> Path | None:
        """The checkpoint file ``initial_state`` names (None for "rest" and "dry")."""
        return None if self.initial_state in ("rest", "dry") else Path(self.initial_state)

    def check(self):
        if self.dt_min > self.dt_max:
            raise SceneError(f"transient.dt_min = {self.dt_min:g} s must be <= transient.dt_max "
                             f"= {self.dt_max:g} s")
        if not self.dt_min <= self.dt_initial <= self.dt_max:
            raise SceneError(f"transient.dt_initial = {self.dt_initial:g} s must lie in [dt_min, "
                             f"dt_max] = [{self.dt_min:g}, {self.dt_max:g}] s")

    @property
    def speed_points(self) -> tuple[tuple[float, float], ...]:
        return parse_schedule("transient.speed_schedule", self.speed_schedule)

    @property
    def tension_points(self) -> tuple[tuple[float, float], ...]:
        return parse_schedule("transient.tension_schedule", self.tension_schedule)


@dataclass(frozen=True)
class Output(_Params):
    table = "output"
    directory: str = field(default="results", metadata=dict(kind="str"))
    fields: bool = _flag(True, "write fields.xdmf/.h5 and the two cross-section CSVs "
                               "(false: summary.json alone)")


TABLES = {cls.table: cls for cls in (Tape, Roller, Operation, Air, Contact, Analysis, Numerics,
                                     Transient, Output)}


# The shell model (Kirchhoff: bending D, hoop stiffness E c / R^2 in the wrap) holds for a tape
# thin against the roller; R / c >= 20 is the classical thin-shell bound. The scenes of the text
# have R / c of about 1100-1200, a 250 um web on a 5 mm roller 20.
THIN_SHELL_RATIO = 20.0
# The tape is linearly elastic: its tension strains it by T / (E c Ly), 1.6e-3 on the default
# scene; 5 % is past the yield strain of the tapes' and webs' polymers (PET, PEN: 1-4 %). A
# tension typed in the wrong unit (700 for 0.7 N) strains a 7 um tape by 1.6.
MAX_TENSION_STRAIN = 0.05


@dataclass(frozen=True)
class Scene:
    """A complete, validated scene (all values SI)."""
    tape: Tape = field(default_factory=Tape)
    roller: Roller = field(default_factory=Roller)
    operation: Operation = field(default_factory=Operation)
    air: Air = field(default_factory=Air)
    contact: Contact = field(default_factory=Contact)
    analysis: Analysis = field(default_factory=Analysis)
    numerics: Numerics = field(default_factory=Numerics)
    transient: Transient = field(default_factory=Transient)
    output: Output = field(default_factory=Output)

    def __post_init__(self):
        r, t = self.roller, self.tape
        start = t.length / 4 if r.wrap_start is None else r.wrap_start
        end = 3 * t.length / 4 if r.wrap_end is None else r.wrap_end
        if not start < end:
            raise SceneError(f"roller.wrap_start = {start:g} m must be < roller.wrap_end = {end:g} m")
        if end >= t.length:
            raise SceneError(f"roller.wrap_end = {end:g} m must be < tape.length = {t.length:g} m "
                             "(the wrap must lie inside the span)")
        if end - start > 2 * math.pi * r.radius:
            raise SceneError(f"roller.wrap_end - roller.wrap_start = {end - start:g} m wraps the tape "
                             f"{(end - start) / r.radius:.3g} rad round a roller of radius "
                             f"{r.radius:g} m: must be <= 2 pi (one turn)")
        if r.grooved and r.land_width + r.groove_width > t.width:
            raise SceneError(f"roller.land_width + roller.groove_width = "
                             f"{r.land_width + r.groove_width:g} m must be <= tape.width = {t.width:g} m")
        if not r.grooved:
            for key, value in (("roller.pattern_offset", r.pattern_offset),
                               ("numerics.h_groove_edge", self.numerics.h_groove_edge)):
                if value is not None:
                    raise SceneError(f"{key} = {value:g} m: a smooth roller (roller.grooved = "
                                     "false) has no land-groove pattern for it to set; leave it out")
        if r.pattern_offset is not None and r.pattern_offset >= t.width:
            raise SceneError(f"roller.pattern_offset = {r.pattern_offset:g} m must be < tape.width")
        if t.thickness > r.radius / THIN_SHELL_RATIO:
            raise SceneError(f"tape.thickness = {t.thickness:g} m must be <= roller.radius / "
                             f"{THIN_SHELL_RATIO:g} = {r.radius / THIN_SHELL_RATIO:g} m: the tape is "
                             "a thin (Kirchhoff) shell on the roller, its hoop stiffness E c / R^2")
        object.__setattr__(self, "roller", dataclasses.replace(r, wrap_start=start, wrap_end=end))
        if self.operation.roller_speed is None:  # no slip: the roller turns with the tape
            operation = dataclasses.replace(self.operation, roller_speed=self.operation.tape_speed)
            object.__setattr__(self, "operation", operation)
        self._check_cell()
        self._check_vi()
        self._check_tension()
        self._check_peak_speed()
        self._check_subcritical()

    def _check_cell(self) -> None:
        """The single-land cell is one land-groove cell of a grooved roller, symmetric: what it
        cannot honour is refused, not ignored."""
        r = self.roller
        if self.analysis.domain != "single-land":
            return
        if not r.grooved:
            raise SceneError("roller.grooved = false: a smooth roller has no land-groove cell for "
                             "analysis.domain = 'single-land'; use 'full-width'")
        if r.pattern_offset is not None:
            raise SceneError(f"roller.pattern_offset = {r.pattern_offset:g} m places the lands across "
                             "the full width; the single-land cell (analysis.domain = "
                             "'single-land') is one symmetric cell and has none to place")

    def _check_vi(self) -> None:
        """numerics.rigid_vi finishes the rigid model's dry contact at rest, steady: elsewhere it
        would be ignored (the asperity law) or cannot run (with air, in time)."""
        if not self.numerics.rigid_vi:
            return
        speed = self.operation.tape_speed + self.operation.roller_speed
        if self.contact.model != "rigid":
            raise SceneError(f"numerics.rigid_vi = true: the VI enforces the rigid model's h >= 0; "
                             f"it needs contact.model = 'rigid' (not {self.contact.model!r})")
        if speed > 0:
            raise SceneError(f"numerics.rigid_vi = true: the VI is for dry contact (speed 0), not "
                             f"Vt + Vr = {speed:g} m/s; with air the rigid model's penalty law "
                             "is used (numerics.rigid_vi = false)")
        if self.analysis.kind != "steady":
            raise SceneError("numerics.rigid_vi = true: the VI is for steady dry contact only, "
                             f"not for analysis.kind = {self.analysis.kind!r}")

    def _check_tension(self) -> None:
        """The tension, and a transient run's peak of it, strain the tape by at most
        MAX_TENSION_STRAIN."""
        t, tension = self.tape, self.operation.tension
        stiffness = t.youngs_modulus * t.thickness * t.width  # E c Ly [N]: strain = T / it
        allowed = MAX_TENSION_STRAIN * stiffness
        peak = max((f for _, f in self.transient.tension_points), default=1.0)
        if self.analysis.kind == "transient" and tension * peak > allowed >= tension:
            raise SceneError(f"transient.tension_schedule = {self.transient.tension_schedule!r} "
                             f"takes the tension to {peak:g} x {tension:g} N, which stretches the "
                             f"tape by T / (E c Ly) = {tension * peak / stiffness:.3g}: must be <= "
                             f"{MAX_TENSION_STRAIN:g} (T <= {allowed:.3g} N for this tape), where "
                             "the tape is linearly elastic")
        if tension > allowed:
            raise SceneError(f"operation.tension = {tension:g} N stretches the tape by T / (E c Ly) "
                             f"= {tension / stiffness:.3g}: must be <= {MAX_TENSION_STRAIN:g} "
                             f"(T <= {allowed:.3g} N for this tape), where the tape is linearly "
                             "elastic; bare numbers are SI (N)")

    def _check_peak_speed(self) -> None:
        """A transient run's speed schedule keeps both speeds within MAX_SPEED."""
        peak = max((f for _, f in self.transient.speed_points), default=1.0)
        fastest = max(self.operation.tape_speed, self.operation.roller_speed)
        if self.analysis.kind == "transient" and fastest * peak > MAX_SPEED:
            raise SceneError(f"transient.speed_schedule = {self.transient.speed_schedule!r} takes "
                             f"the speeds to {peak:g} x {fastest:g} m/s: must stay <= "
                             f"{MAX_SPEED:g} m/s, as operation.tape_speed and roller_speed")

    def _check_subcritical(self) -> None:
        """The tape's speed stays below its transverse wave speed c = sqrt(T' / rhoA): there
        T' - rhoA Vt^2 <= 0, the translating tape has no membrane stiffness left (the moving
        string's critical speed) and its steady state no meaning. A transient run is checked at
        its schedules' points: between them f_T T' - rhoA (f_V Vt)^2 is concave in t, so its
        least value is at one of them."""
        tr, rho_a, tension = self.transient, self.tape.mass_per_area, self.tension_per_width
        times = [0.0]
        if self.analysis.kind == "transient":
            times = sorted({t for t, _ in tr.speed_points + tr.tension_points}) or times
        for t in times:
            v = schedule_value(tr.speed_points, t) * self.operation.tape_speed
            f_t = schedule_value(tr.tension_points, t)
            if v > 0 and rho_a * v**2 >= f_t * tension:
                scheduled = self.analysis.kind == "transient" and (tr.speed_points or tr.tension_points)
                when = (f" (at t = {t:g} s of transient.speed_schedule and tension_schedule: "
                        f"{v:g} m/s at {f_t:g} of the tension)" if scheduled else "")
                raise SceneError(
                    f"operation.tape_speed = {self.operation.tape_speed:g} m/s{when} reaches the "
                    f"tape's transverse wave speed c = sqrt(T' / (rho c)) = "
                    f"{math.sqrt(max(f_t, 0.0) * tension / rho_a):.3g} m/s at operation.tension = "
                    f"{f_t * self.operation.tension:g} N: the translating tape is supercritical "
                    f"(T' - rho c Vt^2 = {f_t * tension - rho_a * v**2:.3g} N/m <= 0); keep the "
                    "speed below c (c grows as sqrt(T))")

    @property
    def tension_per_width(self) -> float:
        """T' = T / Ly [N/m]."""
        return self.operation.tension / self.tape.width

    @property
    def belt_wrap_pressure(self) -> float:
        """BWP = T / (R Ly) [Pa]."""
        return self.operation.tension / (self.roller.radius * self.tape.width)

    @property
    def roller_speed(self) -> float:
        """Vr [m/s] (resolved: tape_speed unless set)."""
        return self.operation.roller_speed

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Every parameter in SI, table by table (for the summary)."""
        return {name: dataclasses.asdict(getattr(self, name)) for name in TABLES}


# Optional parameters added after sweep tables were recorded: left out of a scene's identity while
# unset (None means the behaviour from before they existed), so those tables still resume.
LATER_OPTIONAL = (("numerics", "h_wrap_exit"), ("numerics", "h_groove_edge"),
                  ("numerics", "growth_x"))
# How the steady state is reached, not which state it is (the same to solver tolerance; an exit
# refinement or a thicker path only solves a scene that fails without it): never part of a
# scene's identity.
SOLVER_PATH = (("numerics", "coarse_mesh"), ("numerics", "exit_refinements"),
               ("numerics", "path_film_floor"), ("numerics", "path_floor_retries"))


def identity_values(values: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """A copy of a scene's ``to_dict()`` (or a summary's "scene") without [output] and without
    the unset LATER_OPTIONAL keys: what resume hashes compare."""
    out = {table: dict(v) for table, v in values.items() if table != "output"}
    for table, key in LATER_OPTIONAL:
        if table in out and out[table].get(key, None) is None:
            out[table].pop(key, None)
    for table, key in SOLVER_PATH:
        out.get(table, {}).pop(key, None)
    return out


def _parse_override(text: str) -> tuple[str, str, Any]:
    if "=" not in text or "." not in text.split("=", 1)[0]:
        raise SceneError(f"--set {text!r}: expected table.key=value")
    dotted, raw = text.split("=", 1)
    table, key = dotted.strip().split(".", 1)
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()  # a bare word such as rigid, or a value with a unit: 300 um
    return table, key, value


def build_scene(data: dict[str, dict[str, Any]], overrides: list[str] = ()) -> Scene:
    """Make a Scene from nested dicts (TOML tables) plus ``table.key=value`` overrides."""
    merged: dict[str, dict[str, Any]] = {}
    for table, values in data.items():
        if table not in TABLES:
            raise SceneError(f"unknown table [{table}]: allowed are " + ", ".join(TABLES))
        if not isinstance(values, dict):
            raise SceneError(f"[{table}] must be a table of keys")
        merged[table] = dict(values)
    for text in overrides:
        table, key, value = _parse_override(text)
        if table not in TABLES:
            raise SceneError(f"--set {text!r}: unknown table {table!r}: allowed are " + ", ".join(TABLES))
        merged.setdefault(table, {})[key] = value
    parts = {}
    for table, cls in TABLES.items():
        values = merged.get(table, {})
        known = {f.name for f in fields(cls)}
        for key in values:
            if key not in known:
                raise SceneError(f"unknown key {table}.{key}: [{table}] takes " + ", ".join(sorted(known)))
        parts[table] = cls(**values)
    return Scene(**parts)


def read_scene_file(path: str | Path) -> dict:
    """The tables of a TOML scene file; SceneError if it is missing, cannot be read (a
    directory, not text) or is not valid TOML. Read as UTF-8 whatever the locale (TOML's
    encoding), a byte-order mark at the start (Windows editors write one) skipped."""
    try:
        return tomllib.loads(Path(path).read_text(encoding="utf-8-sig"))
    except FileNotFoundError:
        raise SceneError(f"scene file {str(path)!r} does not exist") from None
    except tomllib.TOMLDecodeError as err:
        raise SceneError(f"scene file {str(path)!r} is not valid TOML: {err}") from None
    except (OSError, UnicodeDecodeError) as err:
        why = "a directory" if isinstance(err, IsADirectoryError) else getattr(err, "strerror", None) or str(err)
        raise SceneError(f"scene file {str(path)!r} cannot be read ({why}): a TOML file "
                         f"is expected") from None


def load_scene(path: str | Path | None = None, overrides: list[str] = ()) -> Scene:
    """Read a TOML scene file (None: the defaults) and apply overrides."""
    return build_scene({} if path is None else read_scene_file(path), list(overrides))

