"""Model no more than a scene needs: the cheapest shading method, tessellation and depth format
that meet an error tolerance, with their predicted cost and error.

Error is measured, not guessed: for the given sphere scene (resolution, camera, lights,
material) each candidate is rendered once and scored against the ray-cast truth
(``shading.measure``), tessellations in increasing order, stopping for each method at the first
one that meets the tolerance (finer ones cost more and are not needed). Cost is predicted by a
linear model per method, ``ms = per_fragment * fragments + per_triangle * triangles``, fitted to
timed draws (``CostModel.calibrate``, or ``CostModel.fit`` on the rows of the shading study), so
that it is smooth in the triangle count and does not depend on one noisy timing.

Depth: for surfaces ``separation`` apart (eye depth) between ``distance_min`` and
``distance_max``, the depth formats are tried from the cheapest (16 bits, then 24, float32, then
float32 with reversed-Z) and the first whose predicted z-fighting (the resolution argument of
``truth.predicted_z_fighting``, at every distance of the range) stays within ``depth_tolerance``
is chosen.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

import numpy as np

from pyraster import truth

from .shading import METHODS, ShadingScene, measure, tessellations

__all__ = ["CostModel", "Recommendation", "recommend", "recommend_depth", "z_fighting_risk",
           "DEPTH_CHOICES"]

# Cheapest first: bytes per pixel (2, 4, 4, 4), then reversed-Z's extra set-up (a reversed
# projection, clear depth 0, depth_func "greater", clip_depth "zero_to_one").
DEPTH_CHOICES = (("depth16", False), ("depth24", False), ("float32", False), ("float32", True))


@dataclass
class CostModel:
    """``ms = per_fragment[m] * fragments + per_triangle[m] * triangles`` for each method m."""
    per_fragment: dict[str, float]
    per_triangle: dict[str, float]

    def predict(self, method: str, triangles: int, fragments: int) -> float:
        """Predicted milliseconds of one frame."""
        return self.per_fragment[method] * fragments + self.per_triangle[method] * triangles

    @classmethod
    def fit(cls, rows: Sequence[dict[str, Any]]) -> "CostModel":
        """Least squares on rows with ``method``, ``triangles``, ``fragments`` and ``ms``, with
        both coefficients kept >= 0 (a negative cost per triangle would be noise, and would make
        finer meshes look cheaper)."""
        pf, pt = {}, {}
        for m in {r["method"] for r in rows}:
            rs = [r for r in rows if r["method"] == m and r.get("ms") is not None]
            A = np.array([[r["fragments"], r["triangles"]] for r in rs], dtype=np.float64)
            y = np.array([r["ms"] for r in rs], dtype=np.float64)
            coef = np.linalg.lstsq(A, y, rcond=None)[0]
            if coef[0] < 0 or coef[1] < 0:  # one of them out: the best fit with the other alone
                fits = []
                for j in (0, 1):
                    c = max(float(A[:, j] @ y / max(A[:, j] @ A[:, j], 1e-300)), 0.0)
                    fits.append((float(np.sum((A[:, j] * c - y) ** 2)), j, c))
                _, j, c = min(fits)
                coef = np.zeros(2)
                coef[j] = c
            pf[m], pt[m] = float(coef[0]), float(coef[1])
        return cls(pf, pt)

    @classmethod
    def calibrate(cls, sc: ShadingScene, triangle_counts: Sequence[int] = (320, 5120, 81920),
                  repeat: int = 5, methods: Sequence[str] = METHODS) -> "CostModel":
        """Time each method at a few tessellations of ``sc`` (medians) and fit."""
        rows = []
        refs = (np.zeros((sc.height, sc.width, 4)), np.zeros((sc.height, sc.width, 4)))
        for m in methods:
            for t in triangle_counts:
                rows.append(measure(sc, m, t, repeat=repeat, refs=refs))
        return cls.fit(rows)


@dataclass
class Recommendation:
    """What ``recommend`` chose, and the candidates it weighed (rows with method, triangles,
    the errors, predicted_ms and meets)."""
    method: Optional[str]
    triangles: Optional[int]
    predicted_ms: Optional[float]
    predicted_error: Optional[float]
    metric: str
    tolerance: float
    depth_format: Optional[str] = None
    reversed_z: bool = False
    z_fighting: Optional[float] = None
    candidates: list[dict[str, Any]] = field(default_factory=list)

    @property
    def met(self) -> bool:
        """Whether some candidate met the tolerance."""
        return self.method is not None

    def __str__(self) -> str:
        if not self.met:
            best = min(self.candidates, key=lambda r: r[self.metric])
            return (f"no candidate meets {self.metric} <= {self.tolerance:g}; best: {best['method']}"
                    f" at {best['triangles']:,} triangles ({best[self.metric]:.3g})")
        s = (f"{self.method} at {self.triangles:,} triangles: {self.metric} "
             f"{self.predicted_error:.3g} <= {self.tolerance:g}, about {self.predicted_ms:.2f} ms")
        if self.depth_format is not None:
            s += (f"; depth {self.depth_format}{' with reversed-Z' if self.reversed_z else ''}"
                  f" (predicted z-fighting {self.z_fighting:.3g})")
        return s


def z_fighting_risk(distance, separation: float, near: float, far: float, depth_format: str,
                    reversed_z: bool = False) -> np.ndarray:
    """Probability that surfaces ``separation`` apart at eye depth ``distance`` share a stored
    depth: max(0, 1 - |dz_w| / step), from their exact window depths."""
    d = np.asarray(distance, dtype=np.float64)
    z0 = truth.window_depth(d, near, far, reversed_z)
    z1 = truth.window_depth(d + separation, near, far, reversed_z)
    step = truth.depth_step(0.5 * (z0 + z1), depth_format)
    return np.clip(1.0 - np.abs(z1 - z0) / step, 0.0, 1.0)


def recommend_depth(near: float, far: float, separation: float, distance_min: float,
                    distance_max: float, tolerance: float = 0.0
                    ) -> tuple[Optional[str], bool, float]:
    """(format, reversed_z, predicted worst z-fighting) of the cheapest depth set-up keeping the
    predicted z-fighting within ``tolerance`` at every distance of the range; (None, False,
    best risk) when none does."""
    d = np.geomspace(distance_min, distance_max, 64)
    best = (None, False, 1.0)
    for fmt, rev in DEPTH_CHOICES:
        risk = float(np.max(z_fighting_risk(d, separation, near, far, fmt, rev)))
        if risk <= tolerance:
            return fmt, rev, risk
        if risk < best[2]:
            best = (None, False, risk)
    return best


def recommend(sc: ShadingScene, tolerance: float, *, metric: str = "mean",
              methods: Sequence[str] = METHODS, triangle_counts: Optional[Sequence[int]] = None,
              cost: Optional[CostModel] = None, near: Optional[float] = None,
              far: Optional[float] = None, separation: Optional[float] = None,
              depth_range: Optional[tuple[float, float]] = None,
              depth_tolerance: float = 0.0) -> Recommendation:
    """The cheapest (method, tessellation) whose error on ``sc`` is within ``tolerance``.

    Parameters
    ----------
    sc : ShadingScene
        The sphere, camera, resolution, lights and material.
    tolerance : float
        Largest acceptable error, in the units of ``metric``.
    metric : {"mean", "mean_ss", "interior_max", "wrong"}
        The error measure (see ``shading``); "interior_max" judges the highlight.
    methods, triangle_counts
        The candidates (default: flat, Gouraud, Phong at the shading study's tessellations).
    cost : CostModel, optional
        Default: ``CostModel.calibrate(sc)`` (a few timed draws, about a second).
    near, far, separation, depth_range, depth_tolerance
        When ``separation`` is given, also choose a depth format (``recommend_depth``) for
        surfaces that close, over ``depth_range`` (eye depths; default: the sphere's).

    Returns
    -------
    Recommendation
        ``met`` is False when no candidate meets the tolerance (``str()`` names the best).
    """
    if metric not in ("mean", "mean_ss", "interior_max", "wrong"):
        raise ValueError(f"unknown metric {metric!r}")
    if not tolerance >= 0:
        raise ValueError(f"tolerance must be >= 0, got {tolerance!r}")
    counts = sorted(triangle_counts or tessellations(False))
    cost = cost or CostModel.calibrate(sc)
    ref = sc.truth()  # ray casting is the expensive part: once, unless supersampled is asked
    refs = (ref, sc.truth(samples=4) if metric == "mean_ss" else ref)
    cands: list[dict[str, Any]] = []
    for m in methods:
        for t in counts:
            row = measure(sc, m, t, repeat=0, refs=refs)
            row["predicted_ms"] = cost.predict(m, row["triangles"], row["fragments"])
            row["meets"] = row[metric] <= tolerance
            cands.append(row)
            if row["meets"]:
                break  # finer meshes of this method cost more (per-triangle cost >= 0)
    ok = [r for r in cands if r["meets"]]
    rec = Recommendation(None, None, None, None, metric, tolerance, candidates=cands)
    if ok:
        best = min(ok, key=lambda r: (r["predicted_ms"], r["triangles"]))
        rec.method, rec.triangles = best["method"], best["triangles"]
        rec.predicted_ms, rec.predicted_error = best["predicted_ms"], best[metric]
    if separation is not None:
        view, proj = sc.camera()
        if near is None or far is None:
            from pyraster.shaders.depth import near_far

            n0, f0 = near_far(proj)
            near, far = near if near is not None else n0, far if far is not None else f0
        if depth_range is None:
            dist = float(np.linalg.norm(np.subtract(sc.eye, sc.center)))
            depth_range = (max(dist - sc.radius, near), min(dist + sc.radius, far))
        rec.depth_format, rec.reversed_z, rec.z_fighting = recommend_depth(
            near, far, separation, depth_range[0], depth_range[1], depth_tolerance)
    return rec
