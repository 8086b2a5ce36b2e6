"""Validating and building one object: watertight mesh, convex parts, mass properties, samples.

The object frame has its origin at the centre of mass and keeps the source axes (see
``graspforge.objectlib.types``). Procedural objects are the manifold3d union of their
convex parts, which are kept as their exact convex decomposition; imported meshes are
made solid by ``graspforge.objectlib.repair`` and decomposed with CoACD, cached by mesh
content and parameters.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from importlib import metadata
from pathlib import Path

import manifold3d
import numpy as np
import trimesh

from graspforge.core.errors import InvalidInputError, StageFailedError
from graspforge.objectlib.primitives import Shape
from graspforge.objectlib.procedural import generate
from graspforge.objectlib.repair import MIN_VOLUME_M3, REPAIR_VERSION, NotASolidError, decimate, make_solid
from graspforge.objectlib.types import AffordanceBox, ObjectEntry, ObjectRecord, Repair, RepairTolerance

MIN_SIZE_M, MAX_SIZE_M = 0.005, 1.0  # allowed longest bounding-box side after scaling
AFFORDANCE_TOUCH_M = 0.001  # an affordance box must come this close to the surface
UNION_ATTEMPTS = 4  # unions retried with parts grown by INFLATE_STEP (see _solid_union)
INFLATE_STEP = 2e-4  # relative growth of a part per retry
MAX_PARTS, MAX_PART_VERTICES = 32, 64  # limits on procedural convex parts (MuJoCo mesh geoms)
#: CoACD decomposes a copy of a mesh file's solid with at most this many faces (libigl qslim): its time grows
#: with the faces (a sphere of 20,000 faces: 27 s; of 327,680: over 13 min), while its parts (64 vertices at
#: most, a 5 % concavity threshold) do not need them (the duck scan subdivided to 298k faces: 11 parts from
#: 2,000 faces in 4.9 s, 11 from 10,000 in 15 s). The stored mesh keeps every face.
COACD_MAX_FACES = 2000
COACD_PARAMS: dict[str, object] = {
    "threshold": 0.05,
    "max_convex_hull": 16,
    "max_ch_vertex": 64,
    "decimate": True,
    "preprocess_mode": "auto",
    "preprocess_resolution": 50,
    "resolution": 2000,
    "mcts_iterations": 100,
    "seed": 0,
}


def _where(entry: ObjectEntry) -> str:
    """The one-line prefix naming an entry's file (or generator) and id."""
    if entry.mesh_path is not None:
        return f"{entry.mesh_path}: object '{entry.id}'"
    return f"object '{entry.id}' ({entry.source})"


def _derived_seed(seed: int, key: str) -> int:
    """A 64-bit seed from ``seed`` and a stable string ``key`` (SHA-256)."""
    return int.from_bytes(hashlib.sha256(f"{seed}:{key}".encode()).digest()[:8], "little")


def _hull(points: np.ndarray) -> trimesh.Trimesh:
    """Convex hull of ``points`` (N, 3) m as a mesh whose vertices are the hull's corners."""
    return trimesh.convex.convex_hull(np.asarray(points, dtype=np.float64))


def union_of_parts(hulls: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    """Boolean union (manifold3d) of convex ``hulls``: one mesh, float64 m."""
    manifolds = [
        manifold3d.Manifold(
            manifold3d.Mesh(
                vert_properties=np.ascontiguousarray(h.vertices, dtype=np.float32),
                tri_verts=np.ascontiguousarray(h.faces, dtype=np.uint32),
            )
        )
        for h in hulls
    ]
    out = manifold3d.Manifold.batch_boolean(manifolds, manifold3d.OpType.Add).to_mesh()
    vertices = np.asarray(out.vert_properties, dtype=np.float64)[:, :3]
    return trimesh.Trimesh(vertices, np.asarray(out.tri_verts, dtype=np.int64), process=True)


def _procedural_shape(entry: ObjectEntry) -> Shape:
    """The entry's generated shape, checked against the part limits and the size range."""
    assert entry.generator is not None and entry.seed is not None
    shape = generate(entry.generator, entry.seed, entry.id)
    if not 1 <= len(shape.parts) <= MAX_PARTS:
        raise InvalidInputError(
            f"{_where(entry)}: generator made {len(shape.parts)} convex parts (allowed 1-{MAX_PARTS})"
        )
    largest = max(len(p) for p in shape.parts)
    if largest > MAX_PART_VERTICES:
        raise InvalidInputError(
            f"{_where(entry)}: generator made a convex part of {largest} points (allowed {MAX_PART_VERTICES})"
        )
    points = np.vstack(shape.parts)
    _check_size(_where(entry), entry.scale, points.max(axis=0) - points.min(axis=0))
    return shape


def _check_size(where: str, scale: float, extents: np.ndarray) -> None:
    size = float(np.max(extents))
    if not MIN_SIZE_M <= size <= MAX_SIZE_M:
        # most CAD exports and many scans are in millimetres: say so when scale / 1000 would fit
        in_mm = MIN_SIZE_M <= size / 1000 <= MAX_SIZE_M
        hint = f"; a file in millimetres? set scale: {scale / 1000:g}" if in_mm else ""
        raise InvalidInputError(
            f"{where}: bounding box longest side {size * 1000:.1f} mm is outside "
            f"{MIN_SIZE_M * 1000:.0f} mm - {MAX_SIZE_M:.0f} m (after scale {scale:g}){hint}"
        )


def _text_problem(data: bytes, suffix: str) -> str | None:
    """Why ``data`` cannot be a text mesh file of ``suffix`` (None: it can, or the format is binary)."""
    binary_stl = suffix == ".stl" and len(data) >= 84 and len(data) == 84 + 50 * int.from_bytes(data[80:84], "little")
    if suffix not in (".obj", ".stl", ".off", ".gltf") or binary_stl:
        return None
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as exc:
        kind = {".obj": "text OBJ file", ".off": "text OFF file", ".gltf": "glTF JSON file"}.get(
            suffix, "binary STL (size does not match its triangle count) nor ASCII STL")
        return f"not a {kind} (byte {data[exc.start]:#04x} at offset {exc.start} is not UTF-8 text)"
    return None


def _read_mesh(path: Path, scale: float, where: str) -> trimesh.Trimesh:
    """The mesh file ``path`` scaled by ``scale`` (exact duplicate vertices merged), source frame, float64 m."""
    unreadable = f"{where}: cannot read mesh file"
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InvalidInputError(f"{unreadable}: {exc.strerror or exc}") from None
    problem = _text_problem(data, path.suffix.lower())
    if problem is not None:
        raise InvalidInputError(f"{unreadable}: {problem}")
    try:
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for unparsable files
        detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InvalidInputError(f"{unreadable}: {detail}") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0 or len(loaded.vertices) == 0:
        raise InvalidInputError(f"{where}: empty mesh (no triangles)")
    if not np.isfinite(loaded.vertices).all():
        raise InvalidInputError(f"{where}: mesh has non-finite (NaN/inf) vertex coordinates")
    mesh = trimesh.Trimesh(np.asarray(loaded.vertices, dtype=np.float64) * scale, loaded.faces, process=True)
    if len(mesh.faces) == 0:
        raise InvalidInputError(f"{where}: empty mesh (only degenerate triangles)")
    _check_size(where, scale, mesh.extents)
    return mesh


def load_mesh_file(entry: ObjectEntry, tolerance: RepairTolerance,
                   cache_dir: Path | None) -> tuple[trimesh.Trimesh, Repair]:
    """The entry's mesh file, scaled, checked and made a solid (see ``graspforge.objectlib.repair``).

    Returns the watertight mesh (source frame, float64 m) and what repair did; a mesh that
    cannot be a solid within ``tolerance`` raises ``InvalidInputError`` saying why. Repaired
    meshes are cached in ``cache_dir`` (None: no cache) by the read mesh, the allowed deviation
    and the repair code and library versions.
    """
    assert entry.mesh_path is not None
    where = _where(entry)
    mesh = _read_mesh(entry.mesh_path, entry.scale, where)
    bound = tolerance.bound_m(float(np.max(mesh.extents)))
    key = hashlib.sha256()
    key.update(np.ascontiguousarray(mesh.vertices, dtype="<f8").tobytes())
    key.update(np.ascontiguousarray(mesh.faces, dtype="<i8").tobytes())
    versions = {name: metadata.version(name) for name in ("libigl", "manifold3d", "trimesh")}
    key.update(json.dumps({"repair": REPAIR_VERSION, "bound_m": bound, **versions}, sort_keys=True).encode())
    cache_file = None if cache_dir is None else cache_dir / f"repair-{key.hexdigest()}.npz"
    if cache_file is not None and cache_file.is_file():
        with np.load(cache_file) as data:
            solid = trimesh.Trimesh(data["vertices"], data["faces"], process=False)
            repair = Repair(str(data["method"]), str(data["defects"]), float(data["max_deviation_m"]))
        return solid, repair
    try:
        solid, repair = make_solid(mesh, bound)
    except NotASolidError as exc:
        raise InvalidInputError(f"{where}: {exc}") from None
    with np.errstate(invalid="ignore", divide="ignore"):  # trimesh divides by the volume for the centre of mass
        volume = float(solid.volume)
    if volume < MIN_VOLUME_M3:
        raise InvalidInputError(f"{where}: mesh encloses {volume:.3g} m^3, less than 1 mm^3 (flat or degenerate)")
    if cache_file is not None:
        _save_npz(cache_file, vertices=np.asarray(solid.vertices, dtype=np.float64),
                  faces=np.asarray(solid.faces, dtype=np.int64), method=np.str_(repair.method),
                  defects=np.str_(repair.defects), max_deviation_m=np.float64(repair.max_deviation_m))
    return solid, repair


def _save_npz(cache_file: Path, **arrays: np.ndarray) -> None:
    """Write ``arrays`` to ``cache_file`` atomically (a temporary file in its folder, then a rename)."""
    cache_file.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=cache_file.parent, suffix=".npz.tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, cache_file)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


_DONE = {
    "none": "kept its surface",
    "cleaned": "dropped bad faces, filled small holes and fixed the winding",
    "united": "united its shells",
    "filled": "closed its holes with fans",
    "remeshed": "remeshed its winding-number signed distance",
}


def describe_repair(entry: ObjectEntry, repair: Repair) -> str:
    """One line saying what was wrong with the entry's mesh and what repair did (``""`` if nothing was wrong)."""
    if not repair.defects:
        return ""
    return (f"{_where(entry)}: mesh had {repair.defects}; {_DONE[repair.method]} "
            f"(surface moved by up to {repair.max_deviation_m * 1000:.2f} mm)")


def _check_affordance(entry: ObjectEntry, mesh: trimesh.Trimesh, box: AffordanceBox) -> None:
    samples, _ = trimesh.sample.sample_surface(mesh, 4096, seed=0)
    if not box.contains(np.vstack([mesh.vertices, samples]), margin=AFFORDANCE_TOUCH_M).any():
        raise InvalidInputError(
            f"{_where(entry)}: affordance box (center {np.round(box.center, 4).tolist()}, extents "
            f"{np.round(box.extents, 4).tolist()}) does not touch the object (no surface point within "
            f"{AFFORDANCE_TOUCH_M * 1000:.0f} mm)"
        )


def validate_entry(entry: ObjectEntry, tolerance: RepairTolerance, cache_dir: Path | None = None) -> Repair:
    """Check one entry (repairing its mesh, cached in ``cache_dir``) and say what repair did; raise
    ``InvalidInputError`` (one line naming file/object) on a problem."""
    if entry.mesh_path is None:
        _procedural_shape(entry)
        return Repair()
    mesh, repair = load_mesh_file(entry, tolerance, cache_dir)
    if entry.affordance is not None:
        _check_affordance(entry, mesh, entry.affordance)
    return repair


def convex_decomposition(mesh: trimesh.Trimesh, cache_dir: Path | None) -> list[np.ndarray]:
    """CoACD convex parts (vertex arrays (n_i, 3) float64, mesh frame) of ``mesh`` (decimated to
    ``COACD_MAX_FACES`` first), cached by content + params."""
    import coacd

    key = hashlib.sha256()
    key.update(np.ascontiguousarray(mesh.vertices, dtype="<f8").tobytes())
    key.update(np.ascontiguousarray(mesh.faces, dtype="<i8").tobytes())
    params = {"coacd": metadata.version("coacd"), **COACD_PARAMS}
    if len(mesh.faces) > COACD_MAX_FACES:  # the keys of smaller meshes stay as they were
        params["max_faces"] = COACD_MAX_FACES
    key.update(json.dumps(params, sort_keys=True).encode())
    cache_file = None if cache_dir is None else cache_dir / f"coacd-{key.hexdigest()}.npz"
    if cache_file is not None and cache_file.is_file():
        with np.load(cache_file) as data:
            verts, offsets = data["part_vertices"], data["part_offsets"]
        return [verts[offsets[i] : offsets[i + 1]] for i in range(len(offsets) - 1)]
    coacd.set_log_level("error")
    source = decimate(mesh, COACD_MAX_FACES)
    result = coacd.run_coacd(
        coacd.Mesh(np.asarray(source.vertices, dtype=np.float64), np.asarray(source.faces, dtype=np.int32)),
        **COACD_PARAMS,
    )
    parts = [_hull(np.asarray(v, dtype=np.float64)).vertices for v, _ in result]
    if cache_file is not None:
        offsets = np.cumsum([0] + [len(p) for p in parts]).astype(np.int64)
        _save_npz(cache_file, part_vertices=np.vstack(parts), part_offsets=offsets)
    return parts


def _stores_watertight(mesh: trimesh.Trimesh) -> bool:
    """Whether ``mesh`` stays watertight once moved to its centre of mass and rounded to float32."""
    vertices = (mesh.vertices - mesh.center_mass).astype(np.float32).astype(np.float64)
    return mesh.volume > 0 and trimesh.Trimesh(vertices, mesh.faces).is_watertight


def _solid_union(entry: ObjectEntry, parts: list[np.ndarray]) -> tuple[list[trimesh.Trimesh], trimesh.Trimesh]:
    """Hulls of ``parts`` and their union, which stays watertight when stored as float32.

    Parts that merely touch can leave the union with coincident vertices that merge in
    float32; each retry grows part j about its centroid by ``INFLATE_STEP * attempt * (1 +
    j % 3)`` (at most ~0.2%, deterministic), which turns touching into overlapping.
    """
    for attempt in range(UNION_ATTEMPTS):
        grown = [
            c + (p - c) * (1 + INFLATE_STEP * attempt * (1 + j % 3))
            for j, p in enumerate(parts)
            for c in [p.mean(axis=0)]
        ]
        hulls = [_hull(p) for p in grown]
        mesh = union_of_parts(hulls)
        if _stores_watertight(mesh):
            return hulls, mesh
    raise StageFailedError(f"{_where(entry)}: the union of the convex parts is not a watertight solid")


def build_object(entry: ObjectEntry, *, surface_samples: int, seed: int, cache_dir: Path | None,
                 tolerance: RepairTolerance) -> ObjectRecord:
    """Build one object: mesh, convex parts, mass properties, ``surface_samples`` surface points with normals.

    ``seed`` seeds the surface sampling (combined with the object id); ``cache_dir`` holds
    repaired meshes and CoACD results of imported meshes (None: no cache); ``tolerance`` bounds
    mesh repair.
    """
    if entry.mesh_path is None:
        shape = _procedural_shape(entry)
        hulls, source_mesh = _solid_union(entry, shape.parts)
        source_parts: list[np.ndarray] | None = [h.vertices for h in hulls]
        box = shape.grasp if entry.has_affordance else None
        repair = Repair()
    else:
        source_mesh, repair = load_mesh_file(entry, tolerance, cache_dir)
        source_parts = None
        box = entry.affordance
    offset = np.asarray(source_mesh.center_mass, dtype=np.float64)
    vertices = (source_mesh.vertices - offset).astype(np.float32)
    faces = np.asarray(source_mesh.faces, dtype=np.int32)
    mesh = trimesh.Trimesh(vertices.astype(np.float64), faces, process=False)
    if source_parts is None:
        parts = [p.astype(np.float32) for p in convex_decomposition(mesh, cache_dir)]
    else:
        parts = [(p - offset).astype(np.float32) for p in source_parts]
    volume = float(mesh.volume)
    density = entry.density if entry.density is not None else entry.mass / volume
    mesh.density = density
    tensor = mesh.moment_inertia
    points, face_index = trimesh.sample.sample_surface(
        mesh, surface_samples, seed=_derived_seed(seed, f"{entry.id}:surface")
    )
    return ObjectRecord(
        id=entry.id,
        category=entry.category,
        split=entry.split,
        source=entry.source,
        friction=entry.friction,
        density=float(density),
        mass=float(density * volume),
        volume=volume,
        com=np.asarray(mesh.center_mass, dtype=np.float64),
        inertia=np.array(
            [tensor[0, 0], tensor[1, 1], tensor[2, 2], tensor[0, 1], tensor[0, 2], tensor[1, 2]], dtype=np.float64
        ),
        source_offset=offset,
        vertices=vertices,
        faces=faces,
        part_vertices=np.vstack(parts).astype(np.float32),
        part_offsets=np.cumsum([0] + [len(p) for p in parts]).astype(np.int64),
        surface_points=np.asarray(points, dtype=np.float32),
        surface_normals=np.asarray(mesh.face_normals[face_index], dtype=np.float32),
        affordance=None if box is None else box.translated(-offset),
        repair=repair,
    )
