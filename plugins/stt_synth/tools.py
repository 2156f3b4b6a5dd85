"""Instrument head geometry: each tool type as polygons in a local frame.

Local frame: ``u`` runs along the instrument axis towards the tip (u = 0 where the head meets
the shaft), ``v`` across it; both in shaft radii. The renderer maps them to pixels with the
instrument's position, in-plane angle, depth scale and foreshortening.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["JAWED", "LAPAROSCOPIC", "MATERIALS", "ROBOTIC", "SPECULAR", "TOOL_NAMES", "Part",
           "head_parts"]

# RGB under unit light; "steel" gets the strongest specular stripe.
MATERIALS: dict[str, tuple[float, float, float]] = {
    "steel": (185.0, 190.0, 196.0),
    "dark": (42.0, 42.0, 46.0),
    "gold": (205.0, 168.0, 84.0),
    "blue": (55.0, 85.0, 165.0),
    "white": (215.0, 216.0, 210.0),
    "green": (60.0, 165.0, 95.0),
}
SPECULAR: dict[str, float] = {"steel": 0.9, "dark": 0.35, "gold": 0.7, "blue": 0.4,
                              "white": 0.35, "green": 0.3}

# Tool types of the two subsets (m2cai-tool-tracking names for the laparoscopic subset).
LAPAROSCOPIC = ("grasper", "bipolar", "hook", "clipper", "irrigator", "scissors")
ROBOTIC = ("robot-grasper", "electrocoagulator", "force-sensor", "electrotome")
TOOL_NAMES = LAPAROSCOPIC + ROBOTIC
# Tools whose head opens and closes (the DEF challenge needs one of these).
JAWED = frozenset({"grasper", "bipolar", "clipper", "scissors", "robot-grasper", "electrotome"})


@dataclass(frozen=True)
class Part:
    """One filled polygon of an instrument head (K x 2, (u, v) in shaft radii)."""

    poly: np.ndarray
    material: str


def _rect(u0: float, u1: float, v0: float, v1: float) -> np.ndarray:
    return np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1]], dtype=np.float64)


def _rot(poly: np.ndarray, angle: float, pivot: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    p = poly - np.asarray(pivot)
    return np.stack([p[:, 0] * c - p[:, 1] * s, p[:, 0] * s + p[:, 1] * c], axis=1) + pivot


def _mirror(poly: np.ndarray) -> np.ndarray:
    return poly * np.array([1.0, -1.0])


def _disc(cu: float, cv: float, radius: float, n: int = 14, start: float = 0.0,
          stop: float = 2 * np.pi) -> np.ndarray:
    t = np.linspace(start, stop, n)
    return np.stack([cu + radius * np.cos(t), cv + radius * np.sin(t)], axis=1)


def _jaw(length: float, w0: float, w1: float, teeth: int) -> np.ndarray:
    """Upper jaw from the hinge (0, 0): outer edge above v = 0, serrated inner edge at v = 0."""
    outer = [[0.0, 0.02], [0.0, w0], [length * 0.85, w1], [length, w1 * 0.45]]
    inner = [[length * 1.02, 0.02]]
    if teeth:
        xs = np.linspace(length * 0.95, 0.1, 2 * teeth + 1)
        inner += [[x, 0.02 if k % 2 == 0 else -0.07] for k, x in enumerate(xs)]
    inner.append([0.05, 0.02])
    return np.array(outer + inner, dtype=np.float64)


def _blade(length: float, w0: float, bend: float, lower: bool) -> np.ndarray:
    """A curved scissors blade from the hinge; both blades curve the same way (Metzenbaum)."""
    t = np.linspace(0.0, 1.0, 9)
    centre = bend * t**2
    width = w0 * (1.0 - t) + 0.06
    sign = -1.0 if lower else 1.0
    edge = np.stack([t * length, centre], axis=1)
    back = np.stack([t * length, centre + sign * width], axis=1)[::-1]
    return np.concatenate([edge, back])


def _wrist() -> list[Part]:
    # The robot's wristed joint: a dark collar then a steel pulley block.
    return [Part(_rect(0.0, 0.9, -1.05, 1.05), "dark"), Part(_rect(0.85, 1.8, -0.9, 0.9), "steel")]


def head_parts(tool: str, jaw: float = 0.0) -> list[Part]:
    """The polygons of ``tool``'s head in draw order; ``jaw`` is the opening angle (radians)."""
    half = jaw / 2.0
    if tool == "grasper":
        upper = _rot(_jaw(3.1, 0.72, 0.38, 5), half) + [0.85, 0.0]
        lower = _mirror(_rot(_jaw(3.1, 0.72, 0.38, 5), half)) + [0.85, 0.0]
        return [Part(_rect(0.0, 1.05, -0.85, 0.85), "steel"), Part(lower, "steel"),
                Part(upper, "steel"), Part(_disc(0.85, 0.0, 0.22, 10), "dark")]
    if tool == "bipolar":
        prong = np.array([[0.0, 0.04], [0.0, 0.42], [3.6, 0.2], [4.3, 0.12], [4.35, 0.04]])
        tip = np.array([[3.5, 0.04], [3.5, 0.21], [4.3, 0.12], [4.35, 0.04]])
        a = half * 0.6 + 0.02
        parts = [Part(_rect(0.0, 0.95, -0.8, 0.8), "blue")]
        for sign in (-1.0, 1.0):
            for poly, mat in ((prong, "steel"), (tip, "gold")):
                p = _rot(poly, a) + [0.9, 0.0]
                parts.append(Part(_mirror(p) if sign < 0 else p, mat))
        return parts
    if tool == "hook":
        hook = np.array([[3.1, -0.2], [3.55, -0.2], [3.7, 0.1], [3.65, 1.15], [3.35, 1.15],
                         [3.35, 0.2], [3.1, 0.2]])
        return [Part(_rect(0.0, 1.3, -0.58, 0.58), "dark"), Part(_rect(1.25, 3.3, -0.2, 0.2),
                                                                 "steel"), Part(hook, "steel")]
    if tool == "clipper":
        jawp = np.array([[0.0, 0.06], [0.0, 0.9], [2.3, 0.62], [2.75, 0.3], [2.8, 0.06]])
        clip = np.array([[0.9, 0.06], [2.5, 0.06], [2.5, 0.2], [0.9, 0.2]])
        a = half * 0.7
        parts = [Part(_rect(0.0, 0.95, -0.92, 0.92), "steel")]
        for sign in (1.0, -1.0):
            jp, cp = _rot(jawp, a) + [0.9, 0.0], _rot(clip, a) + [0.9, 0.0]
            if sign < 0:
                jp, cp = _mirror(jp), _mirror(cp)
            parts += [Part(jp, "steel"), Part(cp, "gold")]
        return parts
    if tool == "irrigator":
        tube = np.concatenate([_rect(0.0, 3.4, -0.72, 0.72)[[3, 0]],
                               _disc(3.4, 0.0, 0.72, 12, -np.pi / 2, np.pi / 2)])
        holes = [Part(_disc(u, 0.0, 0.2, 10), "dark") for u in (2.4, 3.0)]
        return [Part(tube, "steel"), Part(_rect(0.0, 0.5, -0.75, 0.75), "dark"), *holes]
    if tool == "scissors":
        up = _rot(_blade(3.3, 0.55, 0.55, False), half) + [0.8, 0.0]
        lo = _rot(_blade(3.3, 0.55, 0.55, True), -half) + [0.8, 0.0]
        return [Part(_rect(0.0, 0.95, -0.8, 0.8), "steel"), Part(lo, "steel"), Part(up, "steel"),
                Part(_disc(0.8, 0.0, 0.2, 10), "gold")]
    if tool == "robot-grasper":
        jawp = _jaw(2.8, 0.85, 0.45, 4)
        window = np.array([[0.7, 0.25], [2.0, 0.2], [2.0, 0.4], [0.7, 0.55]])
        parts = _wrist()
        for sign in (-1.0, 1.0):
            jp, wp = _rot(jawp, half) + [1.75, 0.0], _rot(window, half) + [1.75, 0.0]
            if sign < 0:
                jp, wp = _mirror(jp), _mirror(wp)
            parts += [Part(jp, "steel"), Part(wp, "dark")]
        return parts
    if tool == "electrocoagulator":
        spatula = np.array([[1.75, -0.5], [1.75, 0.5], [3.5, 0.62], [4.15, 0.35], [4.3, 0.0],
                            [4.15, -0.35], [3.5, -0.62]])
        return [*_wrist(), Part(spatula, "steel"), Part(_rect(1.75, 2.3, -0.58, 0.58), "dark")]
    if tool == "force-sensor":
        return [Part(_rect(0.0, 3.2, -1.15, 1.15), "white"),
                Part(_rect(0.55, 0.75, -1.15, 1.15), "dark"),
                Part(_rect(1.15, 2.05, -0.62, 0.62), "green"),
                Part(_rect(2.45, 2.65, -1.15, 1.15), "dark"),
                Part(_rect(3.15, 3.6, -0.8, 0.8), "steel")]
    if tool == "electrotome":
        up = _rot(_blade(2.6, 0.5, 0.45, False), half) + [2.1, 0.0]
        lo = _rot(_blade(2.6, 0.5, 0.45, True), -half) + [2.1, 0.0]
        return [*_wrist(), Part(lo, "steel"), Part(up, "steel"),
                Part(_rect(1.75, 2.4, -0.85, 0.85), "dark")]
    raise ValueError(f"unknown tool type {tool!r}; expected one of {', '.join(TOOL_NAMES)}")
