"""What a failed steady solve is tried again with, and how the tries are reported.

Two cures, each seen to work in the envelope sample (runs/recorded/stress_test_random.txt):

- finer wrap-exit cells (``SolverError.finer_exit``: the speed or compliance path stopped by the
  exit's pressure spike, or a state below vacuum there): the exit's cell size halved, up to
  ``numerics.exit_refinements`` times; 8 of the first samples' 11 failures converged with half
  the cells;
- paths at a thicker film floor (``SolverError.thicker_path``: the compliance path's give-up,
  where the floored film under a tape resting on soft asperities stops it): on the scene's own
  mesh, ``numerics.path_film_floor`` PATH_FLOOR_GROWTH times the larger of it and air.film_floor,
  up to ``numerics.path_floor_retries`` times; the floor then comes down to the scene's at full
  speed, so the state solved is the scene's. Tried after the exit's refinements, and only where
  the try on the scene's own mesh (or the thicker path before) failed so. The two are disjoint on
  the cases measured: neither cures a failure the other cures (the .txt's top block).

A scene that converges at its first try is never touched.
"""
from __future__ import annotations

import dataclasses
import re

from solver.mesh import wrap_exit_size
from solver.nonlinear import SolverError
from solver.scene import MAX_FILM_FLOOR, Scene

PATH_FLOOR_GROWTH = 4.0  # a 10 nm path that stops: 40 nm (the envelope sample's seed 8 #11 converges)


class Tries:
    """The tries of one scene after its first failure ``failed``: :meth:`next_scene` gives the
    scene to solve next (None: no cure left), :meth:`failed` records how it failed, and
    :meth:`error` is the last failure with what the tries before it met."""

    def __init__(self, scene: Scene, failed: SolverError):
        self.scene, self.current = scene, scene
        self.own_mesh, self.last = failed, failed  # the failure on the scene's own mesh, the latest
        self.tried: list[tuple[str, str]] = []     # (setting, where and why) of each failed try
        self.exits = self.paths = 0

    def next_scene(self) -> Scene | None:
        n = self.scene.numerics
        if self.last.finer_exit and not self.paths and self.exits < n.exit_refinements:
            following, self.exits = finer_exit(self.current), self.exits + 1
        elif self.own_mesh.thicker_path and self.paths < n.path_floor_retries:
            floor = PATH_FLOOR_GROWTH * max(self.current.numerics.path_film_floor, self.scene.air.film_floor)
            if floor > MAX_FILM_FLOOR:
                return None
            following, self.paths = thicker_path(self.scene, floor), self.paths + 1
        else:
            return None
        self.tried.append((self.setting(self.current), first_sentence(str(self.last))))
        self.current = following
        return following

    @property
    def solved_exits(self) -> int:
        """Halvings of the wrap exit in the scene tried last (0 on a thicker path's try)."""
        return 0 if self.paths else self.exits

    def failed(self, err: SolverError) -> None:
        self.last = err
        if self.paths:
            self.own_mesh = err  # a thicker path's try is on the scene's own mesh too

    def announce(self) -> str:
        """What the try before :meth:`next_scene`'s met, and what is tried now."""
        setting, why = self.tried[-1]
        if self.paths:
            now = (f"with the paths' film floor at {self.current.numerics.path_film_floor * 1e9:g} nm "
                   f"(numerics.path_floor_retries = {self.scene.numerics.path_floor_retries})")
        else:
            now = (f"with {wrap_exit_size(self.current) * 1e6:g} um "
                   f"(numerics.exit_refinements = {self.scene.numerics.exit_refinements})")
        return f"the steady solve {setting} failed: {why} Solving again from rest {now}."

    def setting(self, scene: Scene) -> str:
        """A try's scene in words: its exit cells and, where thicker than the scene's, its path."""
        text = f"with {wrap_exit_size(scene) * 1e6:g} um wrap-exit cells"
        path = scene.numerics.path_film_floor
        if path != self.scene.numerics.path_film_floor:
            text += f" and the paths' film floor at {path * 1e9:g} nm"
        return text

    def error(self) -> SolverError:
        """The last failure (its type and flags), its message followed by the tries before it."""
        err = self.last
        if not self.tried:
            return err
        keys = [f"numerics.{key} = {count}" for key, count in
                (("exit_refinements", self.exits), ("path_floor_retries", self.paths)) if count]
        before = "; ".join(f"{setting}, {why.rstrip('.')}" for setting, why in self.tried)
        return type(err)(f"{err} The tries before it ({', '.join(keys)}): {before}.", err.diagnosis,
                         finer_exit=err.finer_exit, thicker_path=err.thicker_path)


def finer_exit(scene: Scene) -> Scene:
    """The scene with half its wrap exit's cell size (numerics.h_wrap_exit)."""
    return _numerics(scene, h_wrap_exit=wrap_exit_size(scene) / 2)


def thicker_path(scene: Scene, floor: float) -> Scene:
    """The scene with its speed and compliance paths at a film floor of ``floor`` [m]."""
    return _numerics(scene, path_film_floor=floor)


def _numerics(scene: Scene, **changes) -> Scene:
    return dataclasses.replace(scene, numerics=dataclasses.replace(scene.numerics, **changes))


def first_sentence(text: str) -> str:
    """``text`` up to its first full stop before a capital letter (a failure's where and why)."""
    return re.split(r"(?<=\.)\s+(?=[A-Z])", text, maxsplit=1)[0]


def note(figures: dict) -> str:
    """How a summary's solve was tried again ("" where it converged at its first try)."""
    solver, numerics = figures["solver"], figures["scene"]["numerics"]
    parts = []
    if solver["exit_refinements"]:
        parts.append(f"after {solver['exit_refinements']} wrap-exit refinement(s): "
                     f"{numerics['h_wrap_exit'] * 1e6:g} um exit cells")
    if solver["path_floor_retries"]:
        parts.append(f"after {solver['path_floor_retries']} path-floor retry(s): the paths' film "
                     f"floor at {numerics['path_film_floor'] * 1e9:g} nm")
    return "; ".join(parts)
