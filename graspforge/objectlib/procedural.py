"""Procedural household objects, each built as a list of convex parts.

A generator takes a seeded ``numpy.random.Generator`` and returns a :class:`Shape`: convex
parts (point sets whose convex hulls are the parts) in the generator frame (metres, z up,
resting on z=0, x forward) and, for categories with a grasped part, an affordance box.
The object's mesh is the boolean union of the part hulls, so the parts are an exact convex
decomposition. Adjacent parts always overlap (by ``OVERLAP``) and never share faces or
vertices, which keeps the union free of coincident geometry and therefore watertight.
Every proportion (radius, height, wall thickness, handle size, taper, number of sides,
tilt ...) is drawn per instance, so no two objects of a category are alike.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from graspforge.objectlib.primitives import (
    ANGULAR_OVERLAP,
    CM,
    OVERLAP,
    STAGGER,
    Shape,
    axis_rotation,
    box,
    ellipsoid,
    frustum,
    grasp_box,
    integer,
    rect,
    resting_on_table,
    ring_level,
    tube,
    uniform,
    wedge_ring,
    zfrustum,
)


def object_rng(seed: int, key: str) -> np.random.Generator:
    """A generator seeded from a manifest ``seed`` and a stable per-object ``key`` (SHA-256, not ``hash()``)."""
    digest = hashlib.sha256(f"{seed}:{key}".encode()).digest()
    return np.random.default_rng(int.from_bytes(digest[:16], "little"))


def _hollow(
    rng: np.random.Generator, r_bottom: float, r_top: float, height: float, wall: float, n: int
) -> list[np.ndarray]:
    """An open-top container: a tapered n-wedge wall plus a bottom slab overlapping it."""
    phase = 0.0
    parts = wedge_ring(0.0, height, r_bottom - wall, r_bottom, r_top - wall, r_top, n, phase)
    floor = uniform(rng, 0.8, 1.5) * wall
    parts.append(
        zfrustum(
            STAGGER / 2, floor, r_bottom - wall / 2, r_bottom - wall / 2 + (r_top - r_bottom) * floor / height, n, phase
        )
    )
    return parts


def mug(rng: np.random.Generator) -> Shape:
    """A mug: polygonal wall, bottom, and a C handle made of tube segments (grasp: the handle)."""
    r, h = uniform(rng, 3.2, 4.6) * CM, uniform(rng, 7.5, 11.0) * CM
    wall, n = uniform(rng, 0.35, 0.6) * CM, integer(rng, 10, 16)
    r_top = r * uniform(rng, 1.0, 1.12)
    parts = _hollow(rng, r, r_top, h, wall, n)
    reach, half_h = uniform(rng, 2.0, 3.2) * CM, uniform(rng, 0.3, 0.42) * h
    zc = h * uniform(rng, 0.45, 0.58)
    x0 = r - wall / 2 + (r_top - r) * zc / h
    phi = np.linspace(-np.pi / 2, np.pi / 2, integer(rng, 5, 7) + 1)
    bulge = uniform(rng, 0.8, 1.6)
    path = np.column_stack([x0 + reach * np.cos(phi) ** (1 / bulge), np.zeros_like(phi), zc + half_h * np.sin(phi)])
    handle = tube(path, uniform(rng, 0.35, 0.6) * CM, uniform(rng, 0.5, 0.9) * CM, integer(rng, 6, 8))
    return Shape(parts + handle, grasp_box(handle))


def cup(rng: np.random.Generator) -> Shape:
    """A tapered drinking cup or tumbler without handle."""
    r = uniform(rng, 2.4, 3.6) * CM
    h = uniform(rng, 6.5, 13.0) * CM
    r_top = r + uniform(rng, 0.2, 1.6) * CM
    return Shape(_hollow(rng, r, r_top, h, uniform(rng, 0.25, 0.45) * CM, integer(rng, 10, 20)), None)


def bowl(rng: np.random.Generator) -> Shape:
    """A bowl: a spherical shell made of latitude-band wedges, plus a flat foot."""
    R, wall = uniform(rng, 5.0, 8.5) * CM, uniform(rng, 0.35, 0.6) * CM
    bands = integer(rng, 2, 3)
    n = integer(rng, 8, 9 if bands == 3 else 12)
    t_min, t_max = uniform(rng, 0.35, 0.55), uniform(rng, 1.25, 1.5)  # polar angle from the bottom, rad
    squash = uniform(rng, 0.6, 1.0)  # height / radius
    th = np.linspace(t_min, t_max, bands + 1)
    half = np.pi / n
    parts = []
    for j in range(bands):
        for k in range(n):
            pts = []
            dt = 0.003 * ring_level(k, n)
            for t in (th[j] - (0.02 if j else 0.0) + dt, th[j + 1] - dt):
                for a in (
                    2 * half * (k + 0.01 * j) - half - ANGULAR_OVERLAP,
                    2 * half * (k + 0.01 * j) + half + ANGULAR_OVERLAP,
                ):
                    for rr in (R - wall, R):
                        rr = rr / np.cos(half)
                        pts.append(
                            (rr * np.sin(t) * np.cos(a), rr * np.sin(t) * np.sin(a), squash * (R - rr * np.cos(t)))
                        )
            parts.append(np.array(pts))
    z_foot = squash * (R - (R - wall / 2) * np.cos(t_min))
    r_foot = (R - wall / 2) * np.sin(t_min)
    parts.append(zfrustum(z_foot - wall, z_foot + wall * 0.6, r_foot * 1.05, r_foot * 1.1, n))
    pts = np.vstack(parts)
    return Shape([p - [0, 0, pts[:, 2].min()] for p in parts], None)


def pan(rng: np.random.Generator) -> Shape:
    """A frying/sauce pan: low flared wall, bottom, and a straight tapered handle (grasp: the handle)."""
    r, h, wall = uniform(rng, 4.8, 6.2) * CM, uniform(rng, 2.5, 5.0) * CM, uniform(rng, 0.3, 0.5) * CM
    r_top = r + uniform(rng, 0.3, 1.0) * CM
    parts = _hollow(rng, r, r_top, h, wall, integer(rng, 12, 16))
    length, tilt = uniform(rng, 7.5, 9.5) * CM, uniform(rng, 0.05, 0.3)
    w0, w1, th = uniform(rng, 1.8, 2.4) * CM, uniform(rng, 2.2, 3.0) * CM, uniform(rng, 0.8, 1.3) * CM
    z0 = h * 0.75
    x0 = (r + r_top) / 2 - wall
    rot = axis_rotation("y", -tilt)
    d = rot @ np.array([1.0, 0.0, 0.0])
    p0, p1 = np.array([x0, 0, z0]), np.array([x0, 0, z0]) + length * d
    local = box(np.zeros(3), (1.0, 1.0, 1.0))
    ends = np.array([p0 if c[0] < 0 else p1 for c in local])
    widths = np.where(local[:, 0] < 0, w0, w1)
    handle = ends + (rot @ np.column_stack([np.zeros(8), local[:, 1] * widths, local[:, 2] * th]).T).T
    return Shape(parts + [handle], grasp_box([handle], rot))


def bottle(rng: np.random.Generator) -> Shape:
    """A solid bottle: body, two-step shoulder, neck and cap."""
    n = int(rng.choice([4, 6, 8, 12, 16, 20, 24]))
    r, hb = uniform(rng, 2.4, 4.0) * CM, uniform(rng, 9.0, 15.0) * CM
    r_neck, h_sh, h_neck = uniform(rng, 0.9, 1.4) * CM, uniform(rng, 1.5, 4.0) * CM, uniform(rng, 1.5, 3.5) * CM
    phase = np.pi / n
    r_mid = r_neck + (r - r_neck) * uniform(rng, 0.45, 0.7)
    z1 = hb + h_sh * 0.5
    z2 = hb + h_sh
    z3 = z2 + h_neck
    parts = [
        zfrustum(0.0, hb, r * uniform(rng, 0.92, 1.0), r, n, phase),
        zfrustum(hb - OVERLAP, z1, r * 0.99, r_mid, n, phase),
        zfrustum(z1 - OVERLAP, z2, r_mid * 0.99, r_neck * 1.02, n, phase),
        zfrustum(z2 - OVERLAP, z3, r_neck, r_neck * 0.97, 12),
    ]
    cap_h = uniform(rng, 1.2, 2.4) * CM
    parts.append(zfrustum(z3 - cap_h * 0.5, z3 + cap_h * 0.5, r_neck * 1.15, r_neck * 1.12, 12, np.pi / 12))
    return Shape(parts, None)


def can(rng: np.random.Generator) -> Shape:
    """A food/drink can: cylinder with bevelled ends."""
    n, r, h = integer(rng, 16, 24), uniform(rng, 2.6, 4.2) * CM, uniform(rng, 6.0, 14.0) * CM
    bev = uniform(rng, 0.3, 0.7) * CM
    inset = uniform(rng, 0.15, 0.4) * CM
    return Shape(
        [
            zfrustum(0.0, bev, r - inset, r * 0.995, n),
            zfrustum(bev - OVERLAP, h - bev + OVERLAP, r, r, n, np.pi / n),
            zfrustum(h - bev, h, r * 0.995, r - inset, n),
        ],
        None,
    )


def box_object(rng: np.random.Generator) -> Shape:
    """A packaging box (cereal, tissue, tea ...), chamfered, sometimes with a lid."""
    size = np.sort(rng.uniform([3.0, 5.0, 7.0], [7.0, 12.0, 20.0]) * CM)[rng.permutation(3)]
    ch = uniform(rng, 0.1, 0.6) * CM
    core = [box((0, 0, size[2] / 2), size - 2 * ch * np.eye(3)[i]) for i in range(3)]
    parts = [np.vstack(core)]
    if rng.random() < 0.5:
        lid_h = uniform(rng, 0.8, 2.0) * CM
        lid = size + np.array([0.3, 0.3, 0.0]) * CM
        lid[2] = lid_h
        parts.append(box((0, 0, size[2] - lid_h / 2 + 0.1 * CM), lid))
    return Shape(parts, None)


def jar(rng: np.random.Generator) -> Shape:
    """A jar: body, shoulder and a wider screw lid."""
    n, r, h = integer(rng, 12, 24), uniform(rng, 3.0, 5.0) * CM, uniform(rng, 6.0, 14.0) * CM
    r_neck = r * uniform(rng, 0.75, 0.92)
    lid_h = uniform(rng, 1.2, 2.5) * CM
    return Shape(
        [
            zfrustum(0.0, h, r * uniform(rng, 0.9, 1.0), r, n),
            zfrustum(h - OVERLAP, h + 0.8 * CM, r * 0.99, r_neck, n),
            zfrustum(h + 0.6 * CM, h + 0.6 * CM + lid_h, r_neck * 1.08, r_neck * 1.06, 24, np.pi / 24),
        ],
        None,
    )


def ball(rng: np.random.Generator) -> Shape:
    """A slightly irregular ball or fruit-like ellipsoid."""
    r = uniform(rng, 2.5, 6.0) * CM
    radii = r * rng.uniform(0.88, 1.12, size=3)
    rot = axis_rotation("z", uniform(rng, 0, np.pi)) @ axis_rotation("x", uniform(rng, 0, np.pi))
    return Shape([ellipsoid((0, 0, radii.max()), radii, rot)], None)


def toy(rng: np.random.Generator) -> Shape:
    """A toy made of 3-6 overlapping ellipsoid blobs attached to one another (duck, figurine, bear ...)."""
    centers, radii, parts = [np.zeros(3)], [rng.uniform(1.8, 3.2, size=3) * CM], []
    for _ in range(integer(rng, 2, 5)):
        parent = int(rng.integers(len(centers)))
        d = rng.normal(size=3)
        d[2] = abs(d[2]) + 0.3
        d /= np.linalg.norm(d)
        rad = rng.uniform(0.8, 2.2, size=3) * CM
        dist = 0.7 * (radii[parent].min() + rad.min())
        centers.append(centers[parent] + dist * d)
        radii.append(rad)
    for c, rad in zip(centers, radii):
        rot = axis_rotation("z", uniform(rng, 0, np.pi)) @ axis_rotation("y", uniform(rng, 0, np.pi))
        parts.append(ellipsoid(c, rad, rot, n_lat=5, n_lon=8))
    pts = np.vstack(parts)
    extent = (pts.max(axis=0) - pts.min(axis=0)).max()
    k = min(1.0, 0.2 / extent)
    return Shape([(p - [0, 0, pts[:, 2].min()]) * k for p in parts], None)


def pen(rng: np.random.Generator) -> Shape:
    """A pen or pencil lying along x: body, conical tip, end cap and a clip."""
    n = int(rng.choice([6, 8, 12, 16]))
    r, length = uniform(rng, 0.4, 0.65) * CM, uniform(rng, 11.0, 14.5) * CM
    tip = uniform(rng, 1.2, 2.2) * CM
    z = r
    parts = [
        frustum((0, 0, z), (length, 0, z), r, r, n),
        frustum((length - OVERLAP, 0, z), (length + tip, 0, z), r * 0.98, 0.05 * CM, n),
        frustum((-uniform(rng, 0.3, 1.0) * CM, 0, z), (OVERLAP, 0, z), r * 0.9, r * 0.98, n),
    ]
    if rng.random() < 0.6:
        clip_l = uniform(rng, 3.0, 5.0) * CM
        parts.append(box((clip_l / 2 + 0.5 * CM, 0, z + r + 0.1 * CM), (clip_l, 0.35 * CM, 0.35 * CM)))
    return Shape(parts, None)


def hammer(rng: np.random.Generator) -> Shape:
    """A T-shaped hammer: tapered handle along z, head along x with face and optional claw (grasp: lower handle)."""
    L, n = uniform(rng, 17.0, 21.0) * CM, integer(rng, 8, 12)
    r0, r1 = uniform(rng, 1.0, 1.4) * CM, uniform(rng, 0.7, 1.0) * CM
    sq = uniform(rng, 0.6, 0.85)
    grip_len = L * uniform(rng, 0.45, 0.6)
    grip = frustum((0, 0, 0), (0, 0, grip_len), r0, r0 * 0.95, n, squash=sq)
    neck = frustum((0, 0, grip_len - OVERLAP), (0, 0, L), r0 * 0.94, r1, n, squash=sq)
    hw, hh = uniform(rng, 2.0, 2.8) * CM, uniform(rng, 2.2, 3.0) * CM
    head_len = uniform(rng, 4.0, 6.0) * CM
    zc = L - hh * 0.3
    head = box((0, 0, zc), (head_len, hw, hh))
    face_len = uniform(rng, 2.0, 3.5) * CM
    face = frustum(
        (head_len / 2 - OVERLAP, 0, zc),
        (head_len / 2 + face_len, 0, zc),
        hw * 0.55,
        hw * uniform(rng, 0.5, 0.65),
        integer(rng, 8, 12),
        np.pi / 8,
    )
    parts = [grip, neck, head, face]
    if rng.random() < 0.7:
        cl = uniform(rng, 3.0, 5.0) * CM
        bend = uniform(rng, 0.2, 0.6)
        c1 = np.array([-head_len / 2 - cl / 4 + OVERLAP, 0, zc])
        parts.append(box(c1, (cl / 2 + 2 * OVERLAP, hw * 0.8, hh * 0.7)))
        rot = axis_rotation("y", bend)
        c2 = c1 + rot @ np.array([-cl / 2, 0, 0])
        parts.append(box(c2, (cl / 2, hw * 0.7, hh * 0.45), rot))
    else:
        parts.append(
            frustum(
                (-head_len / 2 + OVERLAP, 0, zc),
                (-head_len / 2 - face_len * 0.8, 0, zc),
                hw * 0.55,
                hw * 0.45,
                8,
                np.pi / 8,
            )
        )
    return Shape(parts, grasp_box([grip]))


def screwdriver(rng: np.random.Generator) -> Shape:
    """A screwdriver along z: bulged handle, ferrule, thin shaft and a flat or cross tip (grasp: the handle)."""
    n = int(rng.choice([6, 8, 10, 12]))
    hl, r = uniform(rng, 8.0, 11.0) * CM, uniform(rng, 1.2, 1.8) * CM
    zb = hl * uniform(rng, 0.3, 0.6)
    handle = [
        zfrustum(0.0, zb, r * uniform(rng, 0.8, 0.95), r, n),
        zfrustum(zb - OVERLAP, hl, r * 0.99, r * uniform(rng, 0.65, 0.85), n),
    ]
    rs, sl = uniform(rng, 0.2, 0.35) * CM, uniform(rng, 5.0, 10.0) * CM
    ferrule = zfrustum(hl - OVERLAP, hl + 1.0 * CM, rs * 2.2, rs * 1.6, 8)
    shaft = zfrustum(hl + 0.5 * CM, hl + sl, rs, rs, 8, np.pi / 8)
    tip_l = uniform(rng, 0.6, 1.2) * CM
    if rng.random() < 0.5:
        tip = np.vstack([rect(hl + sl - OVERLAP, 1.4 * rs, 1.4 * rs), rect(hl + sl + tip_l, 2.4 * rs, 0.5 * rs)])
    else:
        tip = zfrustum(hl + sl - OVERLAP, hl + sl + tip_l, rs, 0.2 * rs, 8, np.pi / 8)
    return Shape(handle + [ferrule, shaft, tip], grasp_box(handle))


def knife(rng: np.random.Generator) -> Shape:
    """A kitchen knife along x: rounded handle, bolster and a thin convex blade (grasp: the handle)."""
    hl, hh, ht = uniform(rng, 8.5, 11.0) * CM, uniform(rng, 1.7, 2.5) * CM, uniform(rng, 1.1, 1.7) * CM
    z = hh / 2
    handle = frustum((0, 0, z), (hl, 0, z), hh / 2, hh / 2 * uniform(rng, 0.85, 1.0), 12, squash=ht / hh)
    bolster = box((hl + 0.4 * CM, 0, z), (1.0 * CM, ht * 0.8, hh * 1.05))
    bl, bh, bt = uniform(rng, 9.0, 12.5) * CM, uniform(rng, 2.2, 4.5) * CM, uniform(rng, 0.15, 0.25) * CM
    x0, z_spine = hl + 0.5 * CM, z + hh * 0.35
    t = np.linspace(0, 1, 7)
    edge = np.column_stack([x0 + bl * t, z_spine - 0.1 * bh - 0.9 * bh * (1 - t ** uniform(rng, 1.5, 3.0))])
    prof = np.vstack([[[x0, z_spine], [x0 + uniform(rng, 0.55, 0.85) * bl, z_spine]], edge])
    blade = np.vstack([np.column_stack([prof[:, 0], np.full(len(prof), y), prof[:, 1]]) for y in (-bt / 2, bt / 2)])
    parts = [handle, bolster, blade]
    parts = resting_on_table(parts)
    return Shape(parts, grasp_box(parts[:1]))


def spatula(rng: np.random.Generator) -> Shape:
    """A spatula/turner along x: round handle, angled neck and a thin head plate (grasp: the handle)."""
    hl, r = uniform(rng, 9.0, 12.0) * CM, uniform(rng, 0.7, 1.1) * CM
    z = r
    handle = frustum((0, 0, z), (hl, 0, z), r * uniform(rng, 0.9, 1.05), r * 0.8, integer(rng, 8, 12),
                     squash=uniform(rng, 0.6, 1.0))
    ang = uniform(rng, 0.15, 0.45)
    rot = axis_rotation("y", ang)
    nl = uniform(rng, 2.5, 4.0) * CM
    p0 = np.array([hl - OVERLAP, 0, z])
    neck = box(p0 + rot @ [nl / 2, 0, 0], (nl + 2 * OVERLAP, r * 1.2, 0.35 * CM), rot)
    p1 = p0 + rot @ [nl, 0, 0]
    hw, hlen, ht = uniform(rng, 5.0, 8.0) * CM, uniform(rng, 5.5, 8.0) * CM, uniform(rng, 0.2, 0.35) * CM
    a = np.linspace(-np.pi / 2, np.pi / 2, 9)
    outline = np.vstack(
        [[[0, -r * 0.6], [0, r * 0.6]], np.column_stack([hlen * 0.6 + hlen * 0.4 * np.cos(a), hw / 2 * np.sin(a)])]
    )
    outline = np.vstack([outline, [[hlen * 0.6, -hw / 2], [hlen * 0.6, hw / 2]]])
    local = np.vstack(
        [np.column_stack([outline[:, 0] - OVERLAP, outline[:, 1], np.full(len(outline), s)]) for s in (-ht / 2, ht / 2)]
    )
    head = p1 + local @ rot.T
    parts = [handle, neck, head]
    parts = resting_on_table(parts)
    return Shape(parts, grasp_box(parts[:1]))


def clamp(rng: np.random.Generator) -> Shape:
    """A C-clamp in the x-z plane: arced back, two arms, screw with pad and T-bar (grasp: the arced back)."""
    gap, reach = uniform(rng, 4.0, 8.0) * CM, uniform(rng, 4.0, 7.0) * CM
    fw, ft = uniform(rng, 1.2, 1.8) * CM, uniform(rng, 0.7, 1.1) * CM
    R = gap / 2 + fw / 2
    zc = R + fw
    phi = np.linspace(np.pi / 2, 3 * np.pi / 2, integer(rng, 4, 6) + 1)
    path = np.column_stack([R * np.cos(phi), np.zeros_like(phi), zc + R * np.sin(phi)])
    back = tube(path, fw / 2, ft / 2, 4)
    top = box((reach / 2, 0, zc + R), (reach + fw / 2, ft, fw))
    bottom = box((reach / 2, 0, zc - R), (reach + fw / 2, ft, fw))
    anvil = zfrustum(zc + R - fw / 2 - 0.6 * CM, zc + R - fw / 2 + OVERLAP, 0.9 * CM, 1.0 * CM, 10, xy=(reach, 0))
    boss = box((reach, 0, zc - R), (fw * 1.4, ft * 1.5, fw * 1.3))
    rs = uniform(rng, 0.35, 0.55) * CM
    sb = zc - R - fw / 2 - uniform(rng, 1.5, 3.0) * CM
    screw = zfrustum(sb, zc + R - fw / 2 - 0.6 * CM - uniform(rng, 0.5, 2.0) * CM, rs, rs, 8, xy=(reach, 0))
    pad = zfrustum(screw[-1, 2] - OVERLAP, screw[-1, 2] + 0.4 * CM, 0.9 * CM, 0.8 * CM, 10, xy=(reach, 0))
    bar_l = uniform(rng, 4.0, 6.0) * CM
    bar = frustum((reach, -bar_l / 2, sb + 0.4 * CM), (reach, bar_l / 2, sb + 0.4 * CM), 0.3 * CM, 0.3 * CM, 8)
    parts = back + [top, bottom, anvil, boss, screw, pad, bar]
    parts = resting_on_table(parts)
    return Shape(parts, grasp_box(parts[: len(back)]))


def drill(rng: np.random.Generator) -> Shape:
    """An L-shaped power drill: body along x, chuck and bit, tilted pistol grip, trigger and battery
    (grasp: the grip)."""
    bl, br = uniform(rng, 10.0, 13.0) * CM, uniform(rng, 2.2, 3.0) * CM
    gl, tilt = uniform(rng, 8.0, 10.5) * CM, uniform(rng, 0.12, 0.35)
    bat = np.array([uniform(rng, 6.5, 8.5), uniform(rng, 5.0, 7.0), uniform(rng, 2.5, 3.5)]) * CM
    zb = bat[2] + gl + br * 0.6
    n = integer(rng, 10, 16)
    sq = uniform(rng, 0.85, 1.15)
    body = frustum((0, 0, zb), (bl, 0, zb), br * uniform(rng, 0.85, 1.0), br * uniform(rng, 0.8, 0.95), n, squash=sq)
    cap = frustum((OVERLAP, 0, zb), (-uniform(rng, 1.0, 2.0) * CM, 0, zb), br * 0.95, br * 0.6, n)
    cl, cr = uniform(rng, 2.5, 3.5) * CM, uniform(rng, 1.2, 1.6) * CM
    chuck = frustum((bl - OVERLAP, 0, zb), (bl + cl, 0, zb), cr, cr * 0.7, 12)
    bit = frustum((bl + cl - OVERLAP, 0, zb), (bl + cl + uniform(rng, 2.5, 5.0) * CM, 0, zb), 0.2 * CM, 0.15 * CM, 8)
    rot = axis_rotation("y", tilt)
    gx = bl * uniform(rng, 0.22, 0.35)
    g_top = np.array([gx, 0, zb - br * 0.5])
    g_dir = rot @ np.array([0, 0, -1.0])
    gw, gd = uniform(rng, 2.2, 3.0) * CM, uniform(rng, 3.0, 4.0) * CM
    g_bot = g_top + g_dir * (zb - br * 0.5 - bat[2] + 0.3 * CM) / -g_dir[2]
    grip = frustum(g_top, g_bot, gd / 2, gd / 2 * uniform(rng, 1.0, 1.2), 10, squash=gw / gd)
    trigger = box(g_top + rot @ [gd / 2 + 0.4 * CM, 0, -1.5 * CM], (1.2 * CM, 0.8 * CM, 2.0 * CM), rot)
    battery = box((g_bot[0] + uniform(rng, -0.5, 1.0) * CM, 0, bat[2] / 2), bat)
    return Shape([body, cap, chuck, bit, grip, trigger, battery], grasp_box([grip], rot))


@dataclass(frozen=True)
class Generator:
    """A procedural generator and the part its affordance box covers (None: no grasped part)."""

    build: Callable[[np.random.Generator], Shape]
    grasped_part: str | None


GENERATORS: dict[str, Generator] = {
    "mug": Generator(mug, "handle"),
    "pan": Generator(pan, "handle"),
    "hammer": Generator(hammer, "lower handle"),
    "screwdriver": Generator(screwdriver, "handle"),
    "knife": Generator(knife, "handle"),
    "spatula": Generator(spatula, "handle"),
    "clamp": Generator(clamp, "arced back of the C frame"),
    "drill": Generator(drill, "pistol grip"),
    "cup": Generator(cup, None),
    "bowl": Generator(bowl, None),
    "bottle": Generator(bottle, None),
    "can": Generator(can, None),
    "box": Generator(box_object, None),
    "jar": Generator(jar, None),
    "ball": Generator(ball, None),
    "toy": Generator(toy, None),
    "pen": Generator(pen, None),
}


def generate(generator: str, seed: int, key: str) -> Shape:
    """The shape of procedural object ``key`` made by ``generator`` from manifest ``seed``."""
    return GENERATORS[generator].build(object_rng(seed, key))
