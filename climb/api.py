"""A small notebook API over climb.planner (docs/api.md).

    from climb import api
    robot = api.load("dsac", I1=1e-3, omega=10)     # a model with parameters set
    gait = robot.gait(guess=[0.47, -2.42, 3.50])     # a verified periodic orbit
    robot.draw(gait, "dsac_gait.png", leaps=4)       # a paper-quality figure

Everything here is a thin layer: the parameters are checked by Model.with_params (names,
groups, ranges), gaits come from planner.sim.accuracy.find_verified_fixed_point, figures from
planner.figures.trajectory. Errors are the same one-line exceptions as the CLI's (docs/errors.md).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from climb.planner.sim.accuracy import DEFAULT_ATOL, DEFAULT_RTOL, find_verified_fixed_point
from climb.planner.sim.model import Model, load_model
from climb.planner.sim.poincare import Section, poincare_map
from climb.planner.sim.shooting import Orbit, orbit_to_dict

__all__ = ["Robot", "load"]


@dataclass(frozen=True)
class Robot:
    """A loaded model with one parameter vector."""
    model: Model
    p: np.ndarray

    # -- parameters ------------------------------------------------------------------------
    def set(self, **settings) -> "Robot":
        """A copy with parameters or nondimensional groups changed (SI; angles also '30deg')."""
        return Robot(self.model, self.model.with_params(settings, base=self.p))

    @property
    def params(self) -> dict:
        return {n: float(v) for n, v in zip(self.model.param_names, self.p)}

    @property
    def groups(self) -> dict:
        return {n: float(v) for n, v in zip(self.model.group_names, self.model.groups(self.p))}

    @property
    def sections(self) -> list:
        return list(self.model.desc.get("section_order") or self.model.desc["sections"])

    # -- gaits -------------------------------------------------------------------------------
    def gait(self, section: str | None = None, period: int = 1, guess=None, rtol: float = DEFAULT_RTOL,
             atol: float = DEFAULT_ATOL, thesis_contact: bool = False) -> Orbit:
        """A periodic orbit of the section map, verified by an independent integration
        (Orbit.accuracy); raises NoOrbit (or AccuracyError) with the reason."""
        return find_verified_fixed_point(self.model, section or self.sections[0], self.p, period=period,
                                         guesses=None if guess is None else [guess],
                                         strict_entry=not thesis_contact, rtol=rtol, atol=atol)

    def simulate(self, start, leaps: int = 10, section: str | None = None):
        """The event-located trajectory from a section point over `leaps` crossings."""
        sec = Section(self.model, section or self.sections[0])
        return poincare_map(self.model, sec, np.asarray(start, dtype=float), self.p, leaps=leaps,
                            record=True).trajectory

    def draw(self, what, path: str, leaps: int = 4, title: str | None = None) -> str:
        """Figure of an Orbit (simulated over `leaps` periods) or of a trajectory, saved to path."""
        from climb.planner.figures.trajectory import plot_trajectory
        if isinstance(what, Orbit):
            sec = Section(self.model, what.section)
            traj = poincare_map(self.model, sec, what.points[0], self.p, leaps=leaps * what.period,
                                record=True).trajectory
            guard = sec.guard
            title = title or f"{self.model.desc['title']}: period-{what.period} gait, {leaps} periods"
        else:
            traj, guard = what, None
        plot_trajectory(self.model, traj, path, section=guard, title=title)
        return path

    def as_dict(self, orbit: Orbit) -> dict:
        """The JSON form of an orbit (what `climb fixed-point --json` prints)."""
        return orbit_to_dict(self.model, orbit)


def load(name: str, root=None, models=None, **settings) -> Robot:
    """A model with settings applied: a built-in name, a name in the `models` folders (or in
    CLIMB_MODELS), a path to a derived model's folder, or `name` under `root` (where
    `climb derive SPEC --out ROOT` wrote it)."""
    m = load_model(name, root=root, models=models)
    return Robot(m, m.with_params(settings))
