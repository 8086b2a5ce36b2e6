"""Grasp-candidate sampling (paper §IV-A): grasp points, approach frames, wrist poses, the open-hand
penetration pre-filter and one object's candidate grid (:func:`sample_object`). No stage code; see
docs/sample.md.

Frames and units: everything is in the object frame (origin at the centre of mass), metres,
radians; quaternions are unit (w, x, y, z) with w >= 0. The palm frame is the hand's root
frame: +x out of the palm's inner face (the approach direction), +z along the fingers.

Definitions (exact, tested):

* approach ``a = -n`` for the outward unit surface normal ``n`` at grasp point ``p``;
* reference finger direction ``z0 = normalize(h - (h . a) a)`` with ``h`` the object +z axis,
  or the object +x axis where ``|a . z| > REFERENCE_SWITCH`` (approach nearly vertical) (the sample
  stage's ``rotation_reference: object``); with ``curvature`` (its default), per grasp type, the ``z0``
  that puts the type's opposition axis (:func:`opposition_angle`) along the direction the surface
  turns most at ``p`` (:func:`curvature_directions`, :func:`opposition_references`), the object
  reference where the patch is flat;
* in-plane rotation ``r`` turns the palm about the approach (right hand about ``a``):
  ``R(r) = [a, y0, z0] @ Rx(r)`` with ``y0 = z0 x a``, i.e. palm +z = ``cos r z0 + sin r (a x z0)``;
* depth ``d``: the grasp type's centre ``g`` (palm frame, ``HandSpec.grasp_centre_of``) lies at ``p + d a``, i.e.
  ``wrist_pos = p + d a - R(r) g``: depth 0 puts the grasp centre on the surface point and
  each further step pushes the whole hand ``depth_step`` deeper along the approach.
"""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np
import trimesh
from scipy.spatial import cKDTree

from graspforge.core.transforms import matrix_to_quat
from graspforge.hand.collision import fcl_geometry
from graspforge.hand.kinematics import forward_kinematics
from graspforge.hand.spec import HandSpec

#: Above this |a . z| the rotation reference is built from object +x instead of +z.
REFERENCE_SWITCH = 0.9
#: Candidates per vectorised broad-phase block (bounds memory to ~ block * G * P * 3 floats).
BLOCK = 2048
#: Why a candidate is pruned: its hand, in the type's open pose, already penetrates the object.
PRUNE_OPEN_HAND = "open_hand_penetrates"


def farthest_point_sampling(points: np.ndarray, k: int, start: int) -> np.ndarray:
    """Farthest-point sampling: (k,) int64 indices into ``points`` (S, 3) float, metres.

    Starts at index ``start``; each next index is the point farthest (Euclidean) from all
    chosen so far, the first such index on ties, so the result is deterministic.
    """
    pts = np.asarray(points, dtype=np.float64)
    if not 0 < k <= len(pts):
        raise ValueError(f"cannot choose {k} of {len(pts)} points")
    chosen = np.empty(k, dtype=np.int64)
    chosen[0] = start
    dist = np.sum((pts - pts[start]) ** 2, axis=1)
    for i in range(1, k):
        j = int(np.argmax(dist))
        chosen[i] = j
        np.minimum(dist, np.sum((pts - pts[j]) ** 2, axis=1), out=dist)
    return chosen


def rotation_angles(rotations: int) -> np.ndarray:
    """(R,) float64 in-plane rotations, radians: ``2 pi i / R`` (15 degrees apart for R = 24)."""
    return 2.0 * np.pi * np.arange(rotations) / rotations


def depth_values(depths: int, step: float, start: float = 0.0) -> np.ndarray:
    """(D,) float64 depths, metres: ``start + i * step``."""
    return start + step * np.arange(depths)


def approach_frames(normals: np.ndarray, angles: np.ndarray, reference: np.ndarray | None = None) -> np.ndarray:
    """Palm orientations (K, R, 3, 3) float64, object frame, for outward ``normals`` (K, 3)
    and in-plane rotations ``angles`` (R,) radians; column 0 (palm +x) is the approach ``-n``.

    ``reference`` (K, 3): the finger direction (palm +z) at rotation 0, projected onto the plane
    normal to the approach; default the object-axis reference of the module docstring."""
    n = np.asarray(normals, dtype=np.float64)
    a = -n / np.linalg.norm(n, axis=1, keepdims=True)
    if reference is None:
        helper = np.where(np.abs(a[:, 2:3]) > REFERENCE_SWITCH, [[1.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]])
    else:
        helper = np.asarray(reference, dtype=np.float64)
    z0 = helper - np.sum(helper * a, axis=1, keepdims=True) * a
    z0 /= np.linalg.norm(z0, axis=1, keepdims=True)
    w = np.cross(a, z0)  # a x z0 = -y0
    c, s = np.cos(angles)[None, :, None], np.sin(angles)[None, :, None]
    z = c * z0[:, None] + s * w[:, None]  # (K, R, 3)
    x = np.broadcast_to(a[:, None], z.shape)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def curvature_directions(points: np.ndarray, normals: np.ndarray, surface_points: np.ndarray,
                         surface_normals: np.ndarray, radius: float, min_spread: float) -> np.ndarray:
    """Per grasp point, the tangent direction (K, 3) float64 across which the surface turns most:
    the principal axis of the tangential parts of the surface-sample normals within ``radius`` m
    (across a thin wall's rim, around a cylinder, across an edge). Zero rows where those tangential
    parts have an RMS below ``min_spread`` (a flat patch: no direction to prefer). The sign is fixed
    so that the direction points away from the object's surface-sample centroid (then +first axis)."""
    pts = np.asarray(points, dtype=np.float64)
    nrm = np.asarray(normals, dtype=np.float64)
    sp, sn = np.asarray(surface_points, dtype=np.float64), np.asarray(surface_normals, dtype=np.float64)
    centroid = sp.mean(axis=0)
    out = np.zeros_like(pts)
    for i, near in enumerate(cKDTree(sp).query_ball_point(pts, radius)):
        tangential = sn[near] - (sn[near] @ nrm[i])[:, None] * nrm[i]
        cov = tangential.T @ tangential / max(len(near), 1)
        values, vectors = np.linalg.eigh(cov)
        if values[-1] < min_spread ** 2:
            continue
        t = vectors[:, -1]
        side = float(np.dot(t, pts[i] - centroid))
        if side < 0 or (side == 0 and t[np.argmax(np.abs(t))] < 0):
            t = -t
        out[i] = t
    return out


def opposition_angle(hand: HandSpec, grasp_type: str) -> float:
    """The in-plane angle (rad), about palm +x (the approach), from palm +z to the grasp type's
    opposition axis: the direction from its first key-link group (the thumb's, in the shipped spec)
    to the centroid of its other key-link groups at its closed pose; 0 (palm +z) for a type with
    fewer than two key-link groups."""
    g = hand.grasp_type(grasp_type)
    if len(g.key_links) < 2:
        return 0.0
    frames = forward_kinematics(hand, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), hand.couple(g.close))

    def centroid(names: tuple[str, ...]) -> np.ndarray:
        pts = []
        for name in names:
            li = hand.link_index(name)
            pts += [frames[li, :3, :3] @ np.asarray(geom.centre) + frames[li, :3, 3] for geom in hand.links[li].geoms]
        return np.mean(pts, axis=0)

    thumb, *others = g.key_links
    v = np.mean([centroid(k) for k in others], axis=0) - centroid(thumb)
    return float(np.arctan2(v[1], v[2]))


def opposition_references(directions: np.ndarray, normals: np.ndarray, angle: float) -> np.ndarray | None:
    """Rotation-0 finger directions (K, 3) that put a grasp type's opposition axis (``angle`` from
    :func:`opposition_angle`) along ``directions`` (K, 3) from :func:`curvature_directions`; rows
    without a direction keep the object-axis reference. None when no row has one."""
    has = np.linalg.norm(directions, axis=1) > 0
    if not has.any():
        return None
    a = -np.asarray(normals, dtype=np.float64)
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    default = approach_frames(normals, np.zeros(1))[:, 0, :, 2]
    t = directions - np.sum(directions * a, axis=1, keepdims=True) * a
    t[has] /= np.linalg.norm(t[has], axis=1, keepdims=True)
    # palm +z at rotation r is R_a(r) z0; the opposition axis is R_a(-angle) z, so z0 = R_a(angle) t
    z0 = np.cos(angle) * t + np.sin(angle) * np.cross(a, t)
    return np.where(has[:, None], z0, default)


def wrist_positions(points: np.ndarray, rot: np.ndarray, depths: np.ndarray, grasp_centre: np.ndarray) -> np.ndarray:
    """Wrist (palm-frame origin) positions (K, D, R, 3) float64, metres, object frame.

    ``points`` (K, 3) grasp points; ``rot`` (K, R, 3, 3) palm orientations from
    :func:`approach_frames`; ``depths`` (D,) metres; ``grasp_centre`` (3,) palm frame (one grasp type's).
    The grasp centre of candidate (k, d, r) lies at ``points[k] + depths[d] * rot[k, r, :, 0]``.
    """
    p = np.asarray(points, dtype=np.float64)[:, None, None, :]
    a = rot[:, None, :, :, 0]  # (K, 1, R, 3)
    centre_offset = np.einsum("krij,j->kri", rot, np.asarray(grasp_centre, dtype=np.float64))[:, None]
    return p + np.asarray(depths, dtype=np.float64)[None, :, None, None] * a - centre_offset


@dataclass(frozen=True)
class OpenHand:
    """The hand frozen in one open pose: rigid FCL primitives in the palm frame.

    ``transforms`` (G, 4, 4) primitive → palm; ``extent`` (G, 3, 3) columns spanning each
    primitive's core (half box edges, half capsule segment; zero for spheres) in the palm
    frame and ``radius`` (G,) metres, so a primitive's AABB under rotation R has half
    extents ``|R @ extent|.sum(-1) + radius``.
    """

    geometries: tuple[fcl.CollisionGeometry, ...]
    transforms: np.ndarray
    extent: np.ndarray
    radius: np.ndarray

    @classmethod
    def build(cls, hand: HandSpec, theta: np.ndarray) -> OpenHand:
        """The hand at joint angles ``theta`` (J,) radians (couplings applied), wrist at the identity."""
        frames = forward_kinematics(hand, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), hand.couple(theta))
        geoms, transforms, extent, radius = [], [], [], []
        for li, link in enumerate(hand.links):
            for g in link.geoms:
                local = np.eye(4)
                local[:3, :3] = g.rotation
                local[:3, 3] = g.centre
                t = frames[li] @ local
                if g.type == "capsule":
                    half, r = np.array([0.0, 0.0, 0.5 * g.length]), g.radius
                elif g.type == "box":
                    half, r = np.asarray(g.half_size, dtype=np.float64), 0.0
                else:
                    half, r = np.zeros(3), g.radius
                geoms.append(fcl_geometry(g))
                transforms.append(t)
                extent.append(t[:3, :3] * half[None, :])
                radius.append(r)
        return cls(tuple(geoms), np.stack(transforms), np.stack(extent), np.asarray(radius))


@dataclass(frozen=True)
class ConvexParts:
    """An object as its convex parts (FCL convex hulls, object frame) with their AABBs (P, 3)."""

    objects: tuple[fcl.CollisionObject, ...]
    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def build(cls, parts: list[np.ndarray]) -> ConvexParts:
        """From convex parts, each (n_i, 3) metres, object frame (the hull of each is used)."""
        objects, lower, upper = [], [], []
        for vertices in parts:
            hull = trimesh.convex.convex_hull(np.asarray(vertices, dtype=np.float64))
            faces = np.hstack([np.full((len(hull.faces), 1), 3), hull.faces]).ravel()
            objects.append(fcl.CollisionObject(fcl.Convex(hull.vertices, len(hull.faces), faces), fcl.Transform()))
            lower.append(hull.vertices.min(axis=0))
            upper.append(hull.vertices.max(axis=0))
        return cls(tuple(objects), np.stack(lower), np.stack(upper))


def open_hand_penetration(hand: OpenHand, parts: ConvexParts, wrist_pos: np.ndarray, wrist_rot: np.ndarray,
                          stop_above: float | None = None) -> np.ndarray:
    """FCL penetration depth (N,) float64, metres (0 where free), of the open hand into the object.

    ``wrist_pos`` (N, 3) metres and ``wrist_rot`` (N, 3, 3), object frame. The value is the
    largest ``penetration_depth`` FCL (GJK/EPA) reports over the (hand primitive, convex part)
    pairs, i.e. the maximum of ``HandCollision.penetration`` against each part. With
    ``stop_above`` a candidate's remaining pairs are skipped once one pair is deeper than it:
    its value is then that pair's depth (> stop_above, at most the maximum). Pairs are tried
    in primitive-then-part order; pairs whose exact AABBs are disjoint cannot touch and are
    skipped (a conservative broad phase).
    """
    wrist_pos = np.asarray(wrist_pos, dtype=np.float64)
    wrist_rot = np.asarray(wrist_rot, dtype=np.float64)
    out = np.zeros(len(wrist_pos))
    part_centre = 0.5 * (parts.lower + parts.upper)
    part_half = 0.5 * (parts.upper - parts.lower)
    prim_objects = [fcl.CollisionObject(g, fcl.Transform()) for g in hand.geometries]
    request = fcl.CollisionRequest(num_max_contacts=1, enable_contact=True)
    limit = np.inf if stop_above is None else stop_above
    for lo in range(0, len(wrist_pos), BLOCK):
        rot = wrist_rot[lo : lo + BLOCK]
        pos = wrist_pos[lo : lo + BLOCK]
        prim_rot = rot[:, None] @ hand.transforms[None, :, :3, :3]  # (n, G, 3, 3)
        prim_pos = (rot @ hand.transforms[:, :3, 3].T).transpose(0, 2, 1) + pos[:, None]  # (n, G, 3)
        half = np.abs(rot[:, None] @ hand.extent[None]).sum(-1) + hand.radius[None, :, None]  # (n, G, 3)
        overlap = np.ones((len(rot), len(hand.geometries), len(parts.objects)), dtype=bool)  # (n, G, P)
        for axis in range(3):
            overlap &= (np.abs(prim_pos[:, :, None, axis] - part_centre[:, axis])
                        <= half[:, :, None, axis] + part_half[:, axis])
        n_idx, g_idx, p_idx = np.nonzero(overlap)
        last = (-1, -1)
        for n, g, p in zip(n_idx.tolist(), g_idx.tolist(), p_idx.tolist()):
            if out[lo + n] > limit:
                continue
            obj = prim_objects[g]
            if (n, g) != last:
                obj.setTransform(fcl.Transform(prim_rot[n, g], prim_pos[n, g]))
                last = (n, g)
            result = fcl.CollisionResult()
            if fcl.collide(obj, parts.objects[p], request, result):
                depth = max((c.penetration_depth for c in result.contacts), default=0.0)
                if depth > out[lo + n]:
                    out[lo + n] = depth
    return out


@dataclass(frozen=True)
class SampleGrid:
    """The candidate grid of an object: ``num_points`` grasp points x ``depths`` (``depth_start_m`` + i *
    ``depth_step_m``, m) x ``rotations`` (360 / rotations degrees apart) x ``grasp_types``; rotation 0 from
    ``rotation_reference`` (``object`` or ``curvature``: surface samples within ``curvature_radius_m`` m whose
    normals' tangential RMS reaches ``curvature_min_spread``); an open hand deeper than
    ``penetration_tolerance_m`` m in the object is pruned. The sample stage's config gives it (``SampleConfig.grid``).
    """

    num_points: int
    depths: int
    depth_step_m: float
    depth_start_m: float
    rotations: int
    grasp_types: tuple[str, ...]
    rotation_reference: str
    curvature_radius_m: float
    curvature_min_spread: float
    penetration_tolerance_m: float


@dataclass(frozen=True)
class ObjectCandidates:
    """The candidate grid of one object, in candidate order (K points, D depths, R rotations, T types).

    ``point_indices`` (K,) into the surface samples; ``points``/``normals`` (K, 3) float64
    object frame; ``depths`` (D,) m; ``angles`` (R,) rad; ``type_indices`` (T,) into
    ``hand.grasp_type_names``, ascending; ``wrist_pos`` (K, D, R, T, 3) m (each type's own grasp centre); ``wrist_quat``
    (K, R, T, 4) wxyz (each type's own frames); ``penetration`` (K*D*R*T,) m and ``pruned`` (K*D*R*T,) bool.
    """

    point_indices: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    depths: np.ndarray
    angles: np.ndarray
    type_indices: np.ndarray
    wrist_pos: np.ndarray
    wrist_quat: np.ndarray
    penetration: np.ndarray
    pruned: np.ndarray


def sample_object(hand: HandSpec, config: SampleGrid, surface_points: np.ndarray, surface_normals: np.ndarray,
                  parts: list[np.ndarray], start: int) -> ObjectCandidates:
    """Candidates of one object on the grid ``config`` from its surface samples (S, 3) and normals (S, 3), object
    frame, and convex parts; ``start`` is the farthest-point-sampling start index."""
    idx = farthest_point_sampling(surface_points, config.num_points, start)
    points = np.asarray(surface_points, dtype=np.float64)[idx]
    normals = np.asarray(surface_normals, dtype=np.float64)[idx]
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    angles = rotation_angles(config.rotations)
    depths = depth_values(config.depths, config.depth_step_m, config.depth_start_m)
    type_indices = np.array(sorted(hand.grasp_type_names.index(t) for t in config.grasp_types), dtype=np.int64)
    names = [hand.grasp_type_names[t] for t in type_indices]
    directions = None
    if config.rotation_reference == "curvature":
        directions = curvature_directions(points, normals, surface_points, surface_normals,
                                          config.curvature_radius_m, config.curvature_min_spread)
    # per type: palm orientations (K, R, 3, 3), and the key under which types share an open-hand check
    rots, ref_keys = [], []
    for name in names:
        reference = None
        if directions is not None:
            reference = opposition_references(directions, normals, opposition_angle(hand, name))
        rots.append(approach_frames(normals, angles, reference))
        ref_keys.append(b"" if reference is None else reference.tobytes())
    centres = [np.asarray(hand.grasp_types[t].grasp_centre, dtype=np.float64) for t in type_indices]
    # (K, D, R, T, 3)
    pos = np.stack([wrist_positions(points, rot, depths, g) for rot, g in zip(rots, centres)], axis=3)
    k, d, r = pos.shape[:3]
    convex = ConvexParts.build(parts)
    by_pose: dict[bytes, np.ndarray] = {}  # types sharing open pose, grasp centre and frames share one check
    columns = []
    for i, t in enumerate(type_indices):
        theta = hand.grasp_types[t].open
        key = theta.tobytes() + centres[i].tobytes() + ref_keys[i]
        if key not in by_pose:
            flat_rot = np.broadcast_to(rots[i][:, None], (k, d, r, 3, 3)).reshape(-1, 3, 3)
            by_pose[key] = open_hand_penetration(OpenHand.build(hand, theta), convex, pos[:, :, :, i].reshape(-1, 3),
                                                 flat_rot, stop_above=config.penetration_tolerance_m)
        columns.append(by_pose[key])
    penetration = np.stack(columns, axis=1).reshape(-1)
    quats = np.stack([matrix_to_quat(rot) for rot in rots], axis=2)  # (K, R, T, 4)
    return ObjectCandidates(idx, points, normals, depths, angles, type_indices, pos, quats,
                            penetration, penetration > config.penetration_tolerance_m)


def candidate_ids(k: int, d: int, r: int, type_indices: np.ndarray, n_types: int) -> np.ndarray:
    """(k*d*r*T,) int64 ids ``((point * d + depth) * r + rotation) * n_types + type``, in row order."""
    grid = np.arange(k * d * r, dtype=np.int64)[:, None] * n_types + np.asarray(type_indices, dtype=np.int64)[None, :]
    return grid.reshape(-1)
