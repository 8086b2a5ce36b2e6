"""Making imported meshes solid: diagnose the defects, clean, unite shells, close holes or remesh, measure the
deviation.

Scans and CAD exports arrive with open holes, non-manifold edges, duplicate or zero-area faces,
inconsistent winding and several shells. :func:`make_solid` returns a watertight mesh and a
:class:`~graspforge.objectlib.types.Repair` naming what was wrong, what was done and how far the
surface moved (metres, the mesh file's frame after scaling):

1. ``none``: a watertight mesh of one shell, or of shells that do not overlap, is kept as it is
   (only its winding made consistent and outward, as before repair existed).
2. ``cleaned``: zero-area and duplicate faces are dropped, 3- and 4-edge holes filled and the
   winding made consistent per shell (trimesh); the result is used when that closes every shell.
3. ``united``: closed but overlapping shells are united with manifold3d (exact booleans).
4. ``filled``: each loop of open edges is closed by a fan wound against the loop (a missing lid
   becomes a lid); the result is used when it is one closed shell that no fan crosses.
5. ``remeshed``: anything else, closed by those fans (where they overlap they add up: a wall open
   between its two sides gets its rim back), becomes the zero level of a signed distance on a grid
   (libigl; inside where the generalized winding number of the closed surface exceeds 1/2)
   extracted by marching cubes and decimated (libigl ``qslim``). The grid is refined until the
   deviation is within the tolerance or the grid would exceed ``MAX_GRID_CELLS`` cells a side.

The deviation is a symmetric Hausdorff distance measured on vertices and ``DEVIATION_SAMPLES``
seeded surface samples of each mesh: between the result and the cleaned input closed by those
fans. Input surface with the solid on both sides (e.g. the walls of overlapping shells) bounds
nothing and is not compared, nor are fans that cancel each other. A mesh that
cannot be a solid (all vertices in one plane, no enclosed volume, or regions wound inside out
once its holes are closed, such as a corrugated sheet) or whose repair deviates more than the
tolerance is refused with a :class:`NotASolidError` saying why.
"""

from __future__ import annotations

import igl
import manifold3d
import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from graspforge.objectlib.types import Repair

REPAIR_VERSION = 2  # bump when make_solid's output changes for the same input (keys the repair cache)
FLAT_RELATIVE = 1e-6  # a mesh thinner than this fraction of its size is a surface, not a solid
MIN_VOLUME_M3 = 1e-9  # 1 mm^3: below this a mesh encloses no volume
DEVIATION_SAMPLES = 20000  # surface samples per mesh for the Hausdorff distance
GRID_CELLS = 64  # first remesh grid: cells along the longest side (at least; finer when the tolerance asks)
MAX_GRID_CELLS = 128  # finest remesh grid tried (2M nodes for a cube-shaped object)
MAX_REMESH_FACES = 2000  # marching-cubes output is decimated to at most this many faces (CoACD slows with more)
COARSE_STRIDE = 8  # winding numbers are computed exactly on every 8th node, then refined near the surface
EXACT_WINDING_FACES = 1000  # below this many faces the exact winding number is faster than the fast one
GRID_SHIFT = 0.37  # grid origin offset (cells) so that axis-aligned faces never pass through nodes
PROBE_RELATIVE = 1e-5  # fan-closed surfaces are probed this fraction of their size off each sample
MAX_PROBE_MISSES = 1e-3  # share of probes allowed on the wrong side (samples beside a concave edge)


class NotASolidError(ValueError):
    """The mesh cannot be made a solid within the tolerance; the message says why."""


def make_solid(mesh: trimesh.Trimesh, tolerance_m: float) -> tuple[trimesh.Trimesh, Repair]:
    """A watertight, outward-wound version of ``mesh`` (float64 m) and what repair did.

    ``tolerance_m`` bounds the deviation of a cleaned, united, filled or remeshed result.
    """
    _check_not_flat(mesh)
    defects = _Defects(mesh)
    if mesh.is_watertight:
        kept = _outward(mesh.copy())
        if defects.shells == 1 or _disjoint(kept):
            return kept, Repair("none", defects.describe(), 0.0)
    cleaned = _clean(mesh)
    closed = cleaned.is_watertight and cleaned.is_winding_consistent
    if closed and cleaned.body_count == 1:
        result, method = _outward(cleaned), "cleaned"
    elif closed and _shells_closed(cleaned):
        result, method = _unite(cleaned), "united"
    elif (filled := _filled(cleaned)) is not None:
        result, method = filled, "filled"
    else:
        return _remesh(cleaned, defects.describe(), tolerance_m)
    deviation = surface_deviation(cleaned, result)
    _check_tolerance(deviation, tolerance_m, method)
    return result, Repair(method, defects.describe(), deviation)


class _Defects:
    """Counts of what is wrong with a mesh (edges after exact vertex merging)."""

    def __init__(self, mesh: trimesh.Trimesh) -> None:
        _, counts = np.unique(mesh.edges_sorted, axis=0, return_counts=True)
        self.open_edges = int((counts == 1).sum())
        self.nonmanifold_edges = int((counts > 2).sum())
        self.degenerate_faces = int(len(mesh.faces) - mesh.nondegenerate_faces().sum())
        self.duplicate_faces = int(len(mesh.faces) - len(np.unique(np.sort(mesh.faces, axis=1), axis=0)))
        self.inconsistent_winding = not mesh.is_winding_consistent
        self.shells = int(mesh.body_count)

    def describe(self) -> str:
        """E.g. ``"24 open edges, 2 shells"``; ``""`` for a clean single shell."""
        counts = [(self.open_edges, "open edge"), (self.nonmanifold_edges, "non-manifold edge"),
                  (self.duplicate_faces, "duplicate face"), (self.degenerate_faces, "zero-area face")]
        parts = [f"{n} {what}{'s' if n > 1 else ''}" for n, what in counts if n]
        if self.inconsistent_winding:
            parts.append("inconsistent winding")
        if self.shells > 1:
            parts.append(f"{self.shells} shells")
        return ", ".join(parts)


def _check_not_flat(mesh: trimesh.Trimesh) -> None:
    centred = mesh.vertices - mesh.vertices.mean(axis=0)
    normal = np.linalg.svd(centred, full_matrices=False)[2][-1]
    thickness = float(np.ptp(centred @ normal))
    if thickness <= FLAT_RELATIVE * float(np.max(mesh.extents)):
        raise NotASolidError(f"all {len(mesh.vertices)} vertices lie in one plane "
                             f"(thickness {thickness * 1000:.3g} mm): a surface, not a solid")


def _outward(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """``mesh`` with consistent winding and positive volume (in place)."""
    if not mesh.is_winding_consistent:
        trimesh.repair.fix_normals(mesh)
    with np.errstate(invalid="ignore", divide="ignore"):
        if mesh.volume < 0:
            mesh.invert()
    return mesh


def _clean(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Without zero-area and duplicate faces, 3/4-edge holes filled, winding consistent per shell."""
    out = mesh.copy()
    out.update_faces(out.nondegenerate_faces())
    out.update_faces(out.unique_faces())
    out.remove_unreferenced_vertices()
    trimesh.repair.fill_holes(out)
    trimesh.repair.fix_normals(out, multibody=True)
    return out


def _filled(mesh: trimesh.Trimesh) -> trimesh.Trimesh | None:
    """``mesh`` closed by fans (:func:`_close`) if that is a solid as it stands, else None.

    It is when the result is one watertight, consistently wound shell whose ``DEVIATION_SAMPLES``
    surface samples have winding number 1 just inside and 0 just outside (``PROBE_RELATIVE`` of the
    size off the surface; all but ``MAX_PROBE_MISSES`` of them): no fan crosses the surface or
    another fan.
    """
    closed, count = _close(mesh)
    if len(closed.faces) == count:
        return None
    out = trimesh.Trimesh(closed.vertices, closed.faces, process=True)
    if not (out.is_watertight and out.is_winding_consistent and out.body_count == 1):
        return None
    samples, face = trimesh.sample.sample_surface(out, DEVIATION_SAMPLES, seed=0)
    step = PROBE_RELATIVE * float(np.max(out.extents)) * out.face_normals[face]
    winding = _winding(out.vertices, np.asarray(out.faces, dtype=np.int64), np.vstack([samples - step, samples + step]))
    inside, outside = winding[:len(samples)], winding[len(samples):]
    misses = (np.abs(inside - 1.0) > 0.25) | (np.abs(outside) > 0.25)
    return out if misses.mean() <= MAX_PROBE_MISSES else None


def _shells_closed(mesh: trimesh.Trimesh) -> bool:
    return all(s.is_watertight and s.is_winding_consistent for s in mesh.split(only_watertight=False))


def _manifolds(mesh: trimesh.Trimesh) -> list[manifold3d.Manifold]:
    """One manifold3d solid per shell of ``mesh`` (each wound outward)."""
    out = []
    for shell in mesh.split(only_watertight=False):
        shell = _outward(shell)
        vertices = np.ascontiguousarray(shell.vertices, dtype=np.float32)
        faces = np.ascontiguousarray(shell.faces, dtype=np.uint32)
        out.append(manifold3d.Manifold(manifold3d.Mesh(vert_properties=vertices, tri_verts=faces)))
    return out


def _disjoint(mesh: trimesh.Trimesh) -> bool:
    """Whether the closed shells of ``mesh`` enclose disjoint volumes (their union loses no volume)."""
    parts = _manifolds(mesh)
    union = manifold3d.Manifold.batch_boolean(parts, manifold3d.OpType.Add).volume()
    return bool(np.isclose(union, sum(p.volume() for p in parts), rtol=1e-6, atol=0.0))


def _unite(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    out = manifold3d.Manifold.batch_boolean(_manifolds(mesh), manifold3d.OpType.Add).to_mesh()
    vertices = np.asarray(out.vert_properties, dtype=np.float64)[:, :3]
    return trimesh.Trimesh(vertices, np.asarray(out.tri_verts, dtype=np.int64), process=True)


def _winding(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Generalized winding numbers (N,) of ``points`` (N, 3) m w.r.t. the triangles (``faces`` (F, 3))."""
    if len(points) == 0:
        return np.zeros(0)
    if len(faces) < EXACT_WINDING_FACES:
        return igl.winding_number(vertices, faces, points)
    return igl.fast_winding_number(vertices, faces, points)


def _grid_inside(vertices: np.ndarray, faces: np.ndarray, nodes: np.ndarray, distance: np.ndarray,
                 pitch: float) -> tuple[np.ndarray, bool]:
    """Inside mask of grid ``nodes`` (nx, ny, nz, 3) m with unsigned ``distance`` (nx, ny, nz) m to the surface, and
    whether a winding number computed was below -1/2 (a region wound inside out).

    Winding numbers are exact on every ``COARSE_STRIDE``-th node; halving the stride, a new node takes
    the side of its coarse cell when all 8 corners agree and the node is farther from the surface than
    the cell's diagonal, else its winding number is computed. (nx - 1) etc. are multiples of the stride.
    """
    inside = np.zeros(distance.shape, dtype=bool)
    known = np.zeros(distance.shape, dtype=bool)
    s = COARSE_STRIDE
    coarse = (slice(None, None, s),) * 3
    winding = _winding(vertices, faces, nodes[coarse].reshape(-1, 3))
    inside[coarse], known[coarse] = winding.reshape(inside[coarse].shape) > 0.5, True
    inverted = bool((winding < -0.5).any())
    while s > 1:
        half = s // 2
        fine = (slice(None, None, half),) * 3
        sub_inside, sub_known = inside[fine], known[fine]
        corners = sub_inside[::2, ::2, ::2]
        stacked = np.stack([corners[i:i + corners.shape[0] - 1, j:j + corners.shape[1] - 1, k:k + corners.shape[2] - 1]
                            for i in (0, 1) for j in (0, 1) for k in (0, 1)])
        uniform, side = stacked.all(axis=0) | ~stacked.any(axis=0), stacked[0]
        cell = [np.minimum(np.arange(n) // 2, c - 1) for n, c in zip(sub_inside.shape, uniform.shape)]
        ci, cj, ck = np.meshgrid(*cell, indexing="ij")
        far = distance[fine] > s * pitch * np.sqrt(3.0)
        inherit = ~sub_known & uniform[ci, cj, ck] & far
        compute = ~sub_known & ~inherit
        sub_inside[inherit] = side[ci, cj, ck][inherit]
        winding = _winding(vertices, faces, nodes[fine][compute])
        sub_inside[compute], inverted = winding > 0.5, inverted or bool((winding < -0.5).any())
        inside[fine], known[fine] = sub_inside, True
        s = half
    return inside, inverted


def _marching_cubes(mesh: trimesh.Trimesh, pitch: float) -> tuple[trimesh.Trimesh, bool]:
    """The zero level of the winding-number-signed distance to ``mesh`` on a grid of ``pitch`` m, and whether a
    region of the grid is wound inside out (see :func:`_grid_inside`)."""
    pad = (2.0 + GRID_SHIFT) * pitch
    lo = mesh.bounds[0] - pad
    cells = np.ceil((mesh.bounds[1] + pad - lo) / pitch / COARSE_STRIDE).astype(int) * COARSE_STRIDE
    axes = [lo[i] + pitch * np.arange(cells[i] + 1) for i in range(3)]
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    squared, _, _ = igl.point_mesh_squared_distance(nodes.reshape(-1, 3), mesh.vertices, faces)
    distance = np.sqrt(squared).reshape(nodes.shape[:3])
    inside, inverted = _grid_inside(mesh.vertices, faces, nodes, distance, pitch)
    signed = np.where(inside, -distance, distance)
    grid = np.stack([nodes[..., i].ravel(order="F") for i in range(3)], axis=1)  # libigl: index x + nx * (y + ny * z)
    nx, ny, nz = (int(n) for n in signed.shape)
    vertices, tris, _ = igl.marching_cubes(signed.ravel(order="F"), grid, nx, ny, nz, 0.0)
    return trimesh.Trimesh(vertices, tris, process=True), inverted


def decimate(mesh: trimesh.Trimesh, max_faces: int = MAX_REMESH_FACES) -> trimesh.Trimesh:
    """``mesh`` reduced to at most ``max_faces`` faces (libigl qslim), if that keeps it watertight."""
    if len(mesh.faces) <= max_faces:
        return mesh
    vertices, faces, _, _ = igl.qslim(np.asfortranarray(mesh.vertices), np.asfortranarray(mesh.faces, dtype=np.int32),
                                      max_faces)
    out = trimesh.Trimesh(vertices, faces, process=True)
    return out if out.is_watertight and out.is_winding_consistent else mesh


def _remesh(cleaned: trimesh.Trimesh, defects: str, tolerance_m: float) -> tuple[trimesh.Trimesh, Repair]:
    size = float(np.max(cleaned.extents))
    pitch = max(min(tolerance_m, size / GRID_CELLS), size / MAX_GRID_CELLS)
    closed, _ = _close(cleaned)
    while True:
        raw, inverted = _marching_cubes(closed, pitch)
        if inverted:
            raise NotASolidError(f"closing its open edges ({defects}) leaves regions wound inside out (generalized "
                                 "winding number below -1/2): no clear solid")
        with np.errstate(invalid="ignore", divide="ignore"):
            volume = float(raw.volume) if len(raw.faces) else 0.0
        if abs(volume) < MIN_VOLUME_M3 or not raw.is_watertight:
            raise NotASolidError(f"the surface encloses no volume ({defects}; generalized winding number nowhere "
                                 "above 1/2): an open sheet, not a solid")
        result = _outward(decimate(raw))
        deviation = surface_deviation(cleaned, result)
        finer = pitch / 2.0
        if deviation <= tolerance_m or size / finer > MAX_GRID_CELLS:
            break
        pitch = finer
    _check_tolerance(deviation, tolerance_m, f"remeshing on a {pitch * 1000:.3g} mm grid")
    return result, Repair("remeshed", defects, deviation)


def _check_tolerance(deviation: float, tolerance_m: float, how: str) -> None:
    if deviation > tolerance_m:
        raise NotASolidError(f"repair by {how} moves the surface by up to {deviation * 1000:.2f} mm, more than the "
                             f"{tolerance_m * 1000:.2f} mm allowed (objects config repair_tolerance_mm / "
                             "repair_tolerance_fraction)")


def _close(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, int]:
    """``mesh`` with each loop of open edges closed by a fan from the loop's centroid, and its face count.

    Each fan triangle runs its open edge against the face that edge bounds, so every edge of the
    result bounds faces in both directions and its generalized winding number is 1 inside and 0
    outside, even where fans overlap or cross the surface (the two rim circles of a wall open
    between its inner and outer side: their fans cancel over the cavity). The whole is inverted if
    it encloses negative volume. The fans follow the ``len(mesh.faces)`` faces of ``mesh``.
    """
    count = len(mesh.faces)
    open_rows = trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    if len(open_rows):
        edges = np.asarray(mesh.edges, dtype=np.int64)[open_rows]  # directed as in their faces
        n = len(vertices)
        graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
        _, label = connected_components(graph, directed=False)
        loops = np.unique(label[edges[:, 0]], return_inverse=True)[1]
        centroids = np.stack([vertices[np.unique(edges[loops == k])].mean(axis=0) for k in range(loops.max() + 1)])
        vertices = np.vstack([vertices, centroids])
        faces = np.vstack([faces, np.column_stack([edges[:, 1], edges[:, 0], n + loops])])
    triangles = vertices[faces]
    if np.einsum("ij,ij->i", triangles[:, 0], np.cross(triangles[:, 1], triangles[:, 2])).sum() < 0:
        faces = faces[:, ::-1]
    return trimesh.Trimesh(vertices, faces, process=False), count


def _points(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices and ``DEVIATION_SAMPLES`` seeded surface samples of ``mesh``, (N, 3) m, a face of each (N,) and
    their unit normals (N, 3) (a vertex's: trimesh's vertex normal)."""
    samples, face = trimesh.sample.sample_surface(mesh, DEVIATION_SAMPLES, seed=0)
    vertex_face = np.full(len(mesh.vertices), len(mesh.faces), dtype=np.int64)  # unreferenced: past the last face
    np.minimum.at(vertex_face, np.asarray(mesh.faces).ravel(), np.repeat(np.arange(len(mesh.faces)), 3))
    normals = np.vstack([mesh.vertex_normals, mesh.face_normals[face]])
    return np.vstack([mesh.vertices, samples]), np.concatenate([vertex_face, face]), normals


def _distances(points: np.ndarray, mesh: trimesh.Trimesh) -> np.ndarray:
    squared, _, _ = igl.point_mesh_squared_distance(points, mesh.vertices, np.asarray(mesh.faces, dtype=np.int64))
    return np.sqrt(squared)


def surface_deviation(source: trimesh.Trimesh, result: trimesh.Trimesh) -> float:
    """Symmetric Hausdorff distance (m, on vertices and samples) between ``result`` and ``source`` closed by fans.

    Points of the closed source (see :func:`_close`) are compared where they bound its solid, told by
    the winding number ``PROBE_RELATIVE`` of the size off each point on either side: source points
    with the solid on both sides (the walls of overlapping shells) are left out, and so are fan
    points without the solid on exactly one side (fans that cancel each other).
    """
    reference, count = _close(source)
    ref_points, face, normals = _points(reference)
    step = PROBE_RELATIVE * float(np.max(reference.extents)) * normals
    faces = np.asarray(reference.faces, dtype=np.int64)
    inner = _winding(reference.vertices, faces, ref_points - step) > 0.5
    outer = _winding(reference.vertices, faces, ref_points + step) > 0.5
    bounding = np.where(face < count, ~(inner & outer), inner != outer)
    forward = _distances(ref_points[bounding], result)
    backward = _distances(_points(result)[0], reference)
    return float(max(forward.max(initial=0.0), backward.max(initial=0.0)))
