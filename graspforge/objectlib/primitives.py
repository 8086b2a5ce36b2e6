"""Building blocks of the procedural objects: convex point sets (frustums, boxes, ellipsoids, ring wedges,
tubes), the affordance box around grasped parts, and seeded draws.

A convex part is a point set (n, 3) float64 m whose convex hull is the part, in the generator frame
(z up, resting on z=0, x forward). Adjacent parts overlap (by ``OVERLAP``) and never share faces or
vertices, which keeps the union of their hulls free of coincident geometry and therefore watertight.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspforge.core.transforms import matrix_to_quat
from graspforge.objectlib.types import AffordanceBox

CM = 0.01
OVERLAP = 1e-3  # m: how far adjacent convex parts interpenetrate
ANGULAR_OVERLAP = 0.01  # rad: how far adjacent ring wedges interpenetrate
STAGGER = 2e-4  # m: end faces of neighbouring wedges are offset by this, never coplanar
GRASP_PAD = 0.002  # m: margin of an affordance box around its grasped part


@dataclass(frozen=True)
class Shape:
    """Convex parts, each (n_i, 3) float64 m in the generator frame, and the grasp box (or None)."""

    parts: list[np.ndarray]
    grasp: AffordanceBox | None


def axis_rotation(axis: str, angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) about the x, y or z axis by ``angle`` rad."""
    c, s = np.cos(angle), np.sin(angle)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def _basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (u, v) completing unit ``axis`` to a right-handed frame; v lies in the
    axis-y plane when it can."""
    ref = np.array([0.0, 1.0, 0.0]) if abs(axis[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(ref, axis)
    u /= np.linalg.norm(u)
    return u, np.cross(axis, u)


def frustum(p0, p1, r0: float, r1: float, n: int, phase: float = 0.0, squash: float = 1.0) -> np.ndarray:
    """A frustum between points ``p0`` and ``p1`` with n-gon ends of radius r0, r1 (radius along v
    times ``squash``): (2n, 3)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    axis = (p1 - p0) / np.linalg.norm(p1 - p0)
    u, v = _basis(axis)
    a = phase + 2 * np.pi * np.arange(n) / n
    ring = np.cos(a)[:, None] * u + squash * np.sin(a)[:, None] * v
    return np.vstack([p0 + r0 * ring, p1 + r1 * ring])


def zfrustum(z0: float, z1: float, r0: float, r1: float, n: int, phase: float = 0.0, xy=(0.0, 0.0)) -> np.ndarray:
    """A frustum along +z from z0 to z1, n-gon radii r0, r1 (phase about z): (2n, 3)."""
    a = phase + 2 * np.pi * np.arange(n) / n
    rings = []
    for z, r in ((z0, r0), (z1, r1)):
        rings.append(np.column_stack([xy[0] + r * np.cos(a), xy[1] + r * np.sin(a), np.full(n, z)]))
    return np.vstack(rings)


def box(center, size, rot: np.ndarray | None = None) -> np.ndarray:
    """The 8 corners of a box of edge lengths ``size`` centred at ``center``, axes rotated by ``rot``: (8, 3)."""
    corners = (
        np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float) * np.asarray(size) / 2
    )
    r = np.eye(3) if rot is None else rot
    return np.asarray(center, float) + corners @ r.T


def rect(z: float, wx: float, wy: float) -> np.ndarray:
    """The 4 corners of a wx by wy rectangle centred on the z axis at height z: (4, 3)."""
    return np.array([[sx * wx / 2, sy * wy / 2, z] for sx in (-1, 1) for sy in (-1, 1)])


def ellipsoid(center, radii, rot: np.ndarray | None = None, n_lat: int = 6, n_lon: int = 10) -> np.ndarray:
    """Points on an ellipsoid: n_lat latitude rings of n_lon points plus the poles: (n_lat*n_lon + 2, 3)."""
    th = np.pi * np.arange(1, n_lat + 1) / (n_lat + 1)
    ph = 2 * np.pi * np.arange(n_lon) / n_lon
    t, p = np.meshgrid(th, ph, indexing="ij")
    unit = np.column_stack([(np.sin(t) * np.cos(p)).ravel(), (np.sin(t) * np.sin(p)).ravel(), np.cos(t).ravel()])
    unit = np.vstack([unit, [[0, 0, 1], [0, 0, -1]]])
    r = np.eye(3) if rot is None else rot
    return np.asarray(center, float) + (unit * np.asarray(radii)) @ r.T


def ring_level(k: int, n: int) -> int:
    """0, 1, 0, 1 ... around a ring of n wedges (2 for the last of an odd ring): neighbours never share a level."""
    return 2 if (n % 2 and k == n - 1) else k % 2


def wedge_ring(
    z0: float, z1: float, rin0: float, rout0: float, rin1: float, rout1: float, n: int, phase: float = 0.0
) -> list[np.ndarray]:
    """A (possibly tapered) n-sided tube wall from z0 to z1 as n convex wedges of 8 points.

    Radii are apothems (distance to the flat faces) of the inner/outer polygons at z0, z1.
    Neighbouring wedges overlap in angle and their end faces are staggered by
    ``STAGGER`` in z, so no two wedges have coplanar faces.
    """
    parts = []
    half = np.pi / n
    for k in range(n):
        a0 = phase + 2 * half * k - half - ANGULAR_OVERLAP
        a1 = phase + 2 * half * k + half + ANGULAR_OVERLAP
        dz = STAGGER * ring_level(k, n)
        pts = []
        for z, rin, rout in ((z0 + dz, rin0, rout0), (z1 - dz, rin1, rout1)):
            w = (z - z0) / (z1 - z0)
            rin, rout = (1 - w) * rin0 + w * rin1, (1 - w) * rout0 + w * rout1
            for a in (a0, a1):
                for r in (rin, rout):
                    rr = r / np.cos(half)
                    pts.append((rr * np.cos(a), rr * np.sin(a), z))
        parts.append(np.array(pts))
    return parts


def tube(path: np.ndarray, rn: float, rb: float, n: int, binormal=(0.0, 1.0, 0.0)) -> list[np.ndarray]:
    """A tube along a polyline ``path`` (m, 3): one convex part per segment.

    Cross-sections are n-gons with radius ``rn`` in the path's plane and ``rb`` along the
    fixed ``binormal``; each segment is extended by ``OVERLAP`` at both ends, and every
    other segment is 1% thicker so consecutive segments never have coplanar faces.
    """
    b = np.asarray(binormal, float)
    tang = np.gradient(path, axis=0)
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    a = 2 * np.pi * np.arange(n) / n + np.pi / n
    parts = []
    for i in range(len(path) - 1):
        rings = []
        k = 1.0 + 0.01 * (i % 2)
        for j, shift in ((i, -OVERLAP), (i + 1, OVERLAP)):
            t = tang[j]
            nrm = np.cross(b, t)
            nrm /= np.linalg.norm(nrm)
            c = path[j] + shift * t
            rings.append(c + k * rn * np.cos(a)[:, None] * nrm + k * rb * np.sin(a)[:, None] * b)
        parts.append(np.vstack(rings))
    return parts


def grasp_box(parts: list[np.ndarray], rot: np.ndarray | None = None, pad: float = GRASP_PAD) -> AffordanceBox:
    """The box with axes ``rot`` (box -> frame) bounding the points of ``parts``, grown by ``pad`` per side."""
    r = np.eye(3) if rot is None else rot
    local = np.vstack(parts) @ r
    lo, hi = local.min(axis=0) - pad, local.max(axis=0) + pad
    return AffordanceBox(center=r @ ((lo + hi) / 2), extents=hi - lo, rotation=matrix_to_quat(r))


def resting_on_table(parts: list[np.ndarray]) -> list[np.ndarray]:
    """The parts (each (n, 3) float64, metres) shifted along z so the lowest vertex is at z = 0."""
    zmin = np.vstack(parts)[:, 2].min()
    return [p - [0, 0, zmin] for p in parts]


def uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def integer(rng: np.random.Generator, lo: int, hi: int) -> int:
    """An integer in [lo, hi] inclusive."""
    return int(rng.integers(lo, hi + 1))
