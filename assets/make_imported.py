"""Regenerate the imperfect "third-party" meshes in ``assets/imported/`` (outputs are committed).

    python assets/make_imported.py

Each file imitates a defect that real scans and CAD exports have; ``assets/imported_manifest.yaml``
lists them. Everything is deterministic (fixed geometry, seeded noise), so rerunning the script
rewrites identical bytes.

- ``mug_rim_hole.obj``: a mug whose scan missed a patch of the rim (an open hole).
- ``can_no_cap.stl``: a food can exported without its top cap (80 open edges), millimetres.
- ``brick_crack.ply``: a toy brick with studs whose seam vertices were not merged (a crack).
- ``bottle_messy.obj``: a bottle with duplicated and zero-area faces and half its faces flipped.
- ``jar_two_shells.obj``: a jar body and its lid as two overlapping closed shells (a CAD assembly).
- ``blocks_shared_edge.stl``: two toy blocks that touch along one edge (non-manifold edges).
- ``tin_no_lid.stl``: a wide, short food tin exported without its lid (64 open edges), millimetres.
- ``mug_open_rim.obj``: a mug with 2 mm walls whose rim is missing: the wall is open between its
  inner and outer side (two loops, 96 open edges).
- ``brick_open_side.ply``: a toy brick with studs, one side face missing (8 open edges).
- ``coaster_plane.obj``: a flat coaster modelled as a single plane (no volume; must be refused).
- ``garbage.obj``: random bytes with a mesh suffix (not a mesh; must be refused).
"""

from __future__ import annotations

from pathlib import Path

import manifold3d as m3
import numpy as np
import trimesh

OUT = Path(__file__).resolve().parent / "imported"


def _canonical(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """``mesh`` with vertices in lexicographic order and faces sorted (winding kept): manifold3d's output order
    depends on its thread scheduling, the files must not."""
    order = np.lexsort(mesh.vertices.T[::-1])
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    faces = rank[mesh.faces]
    faces = np.stack([np.roll(f, -int(np.argmin(f))) for f in faces]) if len(faces) else faces
    faces = faces[np.lexsort(faces.T[::-1])]
    return trimesh.Trimesh(mesh.vertices[order], faces, process=False)


def _trimesh(m: m3.Manifold) -> trimesh.Trimesh:
    mesh = m.to_mesh()
    vertices = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    return trimesh.Trimesh(vertices, np.asarray(mesh.tri_verts), process=True)


def _drop_faces(mesh: trimesh.Trimesh, keep: np.ndarray) -> trimesh.Trimesh:
    """``mesh`` without the faces where ``keep`` (F,) is False (vertices kept as they are)."""
    return trimesh.Trimesh(mesh.vertices, mesh.faces[keep], process=False)


def mug_rim_hole() -> trimesh.Trimesh:
    """A 9 cm mug (metres) with a C handle; the faces of the rim within 16 mm of one point are missing."""
    cavity = m3.Manifold.cylinder(0.1, 0.035, 0.035, 48).translate((0, 0, 0.006))
    wall = m3.Manifold.cylinder(0.095, 0.04, 0.04, 48) - cavity
    ring = m3.Manifold.cylinder(0.012, 0.03, 0.03, 32, center=True)
    handle = ring - m3.Manifold.cylinder(0.014, 0.022, 0.022, 32, center=True)
    handle = handle.rotate((90.0, 0.0, 0.0)).translate((0.045, 0.0, 0.05)) - m3.Manifold.cylinder(0.1, 0.037, 0.037, 48)
    mesh = _trimesh(wall + handle)
    centres = mesh.triangles_center
    return _drop_faces(mesh, np.linalg.norm(centres - [-0.0375, 0.0, 0.095], axis=1) > 0.016)


def can_no_cap() -> trimesh.Trimesh:
    """A 66 x 115 mm can (millimetres), 80 sides, without its top cap."""
    mesh = _trimesh(m3.Manifold.cylinder(115.0, 33.0, 33.0, 80))
    top = np.abs(mesh.face_normals[:, 2] - 1.0) < 1e-9
    return _drop_faces(mesh, ~top)


def brick_crack() -> trimesh.Trimesh:
    """A 2x4 toy brick (32 x 16 x 11 mm, metres) whose vertices on one seam are 0.05 mm apart, unmerged."""
    body = m3.Manifold.cube((0.032, 0.016, 0.0096), center=False)
    studs = [m3.Manifold.cylinder(0.0017, 0.0024, 0.0024, 16).translate((0.004 + 0.008 * i, 0.004 + 0.008 * j, 0.0096))
             for i in range(4) for j in range(2)]
    mesh = _trimesh(m3.Manifold.batch_boolean([body, *studs], m3.OpType.Add))
    vertices, faces = mesh.vertices.copy(), mesh.faces.copy()
    seam = np.flatnonzero((np.abs(vertices[:, 0]) < 1e-9) & (np.abs(vertices[:, 2]) < 1e-9))
    side = np.abs(mesh.face_normals[:, 0] + 1.0) < 1e-9
    copies = {int(v): len(vertices) + k for k, v in enumerate(seam)}
    vertices = np.vstack([vertices, vertices[seam] + [0.0, 0.0, 5e-5]])
    faces[side] = np.vectorize(lambda v: copies.get(int(v), int(v)))(faces[side])
    return trimesh.Trimesh(vertices, faces, process=False)


def bottle_messy() -> trimesh.Trimesh:
    """A 22 cm bottle (metres): 40 duplicated faces, 12 zero-area faces and every other face flipped."""
    body = m3.Manifold.cylinder(0.15, 0.035, 0.035, 40)
    shoulder = m3.Manifold.cylinder(0.04, 0.035, 0.013, 40).translate((0.0, 0.0, 0.15))
    neck = m3.Manifold.cylinder(0.032, 0.013, 0.013, 40).translate((0.0, 0.0, 0.188))
    mesh = _trimesh(body + shoulder + neck)
    faces = mesh.faces.copy()
    faces[::2] = faces[::2, ::-1]
    degenerate = np.stack([faces[:12, 0], faces[:12, 1], faces[:12, 1]], axis=1)
    return trimesh.Trimesh(mesh.vertices, np.vstack([faces, faces[::20][:40], degenerate]), process=False)


def jar_two_shells() -> trimesh.Trimesh:
    """A 12 cm jar (metres): body and lid are separate closed shells; the lid overlaps the body's top 4 mm."""
    body = _trimesh(m3.Manifold.cylinder(0.1, 0.04, 0.04, 40))
    lid = _trimesh(m3.Manifold.cylinder(0.022, 0.043, 0.043, 40).translate((0.0, 0.0, 0.096)))
    faces = np.vstack([body.faces, lid.faces + len(body.vertices)])
    return trimesh.Trimesh(np.vstack([body.vertices, lid.vertices]), faces, process=False)


def blocks_shared_edge() -> trimesh.Trimesh:
    """Two 4 cm toy blocks (metres), the second resting on the first's top edge: they share one edge."""
    a = trimesh.creation.box((0.04, 0.04, 0.04))
    b = trimesh.creation.box((0.04, 0.04, 0.04))
    b.apply_translation((0.04, 0.0, 0.04))
    return trimesh.util.concatenate([a, b])


def tin_no_lid() -> trimesh.Trimesh:
    """An 85 x 50 mm tin (millimetres), 64 sides, without its lid."""
    mesh = _trimesh(m3.Manifold.cylinder(50.0, 42.5, 42.5, 64))
    return _drop_faces(mesh, ~((mesh.face_normals[:, 2] > 1.0 - 1e-9) & (mesh.triangles_center[:, 2] > 49.0)))


def mug_open_rim() -> trimesh.Trimesh:
    """A 12 cm mug (metres) with 2 mm walls and a handle, without the faces of its rim."""
    ring = m3.Manifold.cylinder(0.012, 0.035, 0.035, 32, center=True) - m3.Manifold.cylinder(0.014, 0.027, 0.027, 32,
                                                                                             center=True)
    handle = ring.rotate((90.0, 0.0, 0.0)).translate((0.045, 0.0, 0.06)) - m3.Manifold.cylinder(0.12, 0.039, 0.039, 48)
    cavity = m3.Manifold.cylinder(0.12, 0.038, 0.038, 48).translate((0.0, 0.0, 0.002))
    mesh = _trimesh(m3.Manifold.cylinder(0.12, 0.04, 0.04, 48) - cavity + handle)
    return _drop_faces(mesh, ~((mesh.face_normals[:, 2] > 1.0 - 1e-9) & (mesh.triangles_center[:, 2] > 0.1199)))


def brick_open_side() -> trimesh.Trimesh:
    """A 64 x 32 mm toy brick with eight studs (metres), subdivided once, without its -y side."""
    body = m3.Manifold.cube((0.064, 0.032, 0.0192))
    studs = [m3.Manifold.cylinder(0.0034, 0.0048, 0.0048, 16).translate((0.008 + 0.016 * i, 0.008 + 0.016 * j, 0.0192))
             for i in range(4) for j in range(2)]
    mesh = _trimesh(m3.Manifold.batch_boolean([body, *studs], m3.OpType.Add))
    mesh = _canonical(mesh).subdivide()
    return _drop_faces(mesh, mesh.face_normals[:, 1] > -1.0 + 1e-9)


def coaster_plane() -> trimesh.Trimesh:
    """A 10 cm square coaster as a single plane (two triangles, metres)."""
    vertices = np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0]], dtype=np.float64)
    return trimesh.Trimesh(vertices, [[0, 1, 2], [0, 2, 3]], process=False)


def garbage() -> bytes:
    """2 KiB of seeded random bytes."""
    return np.random.default_rng(0).integers(0, 256, 2048, dtype=np.uint8).tobytes()


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    _canonical(mug_rim_hole()).export(OUT / "mug_rim_hole.obj")
    _canonical(can_no_cap()).export(OUT / "can_no_cap.stl")
    _canonical(brick_crack()).export(OUT / "brick_crack.ply")
    _canonical(bottle_messy()).export(OUT / "bottle_messy.obj")
    _canonical(jar_two_shells()).export(OUT / "jar_two_shells.obj")
    _canonical(blocks_shared_edge()).export(OUT / "blocks_shared_edge.stl")
    _canonical(tin_no_lid()).export(OUT / "tin_no_lid.stl")
    _canonical(mug_open_rim()).export(OUT / "mug_open_rim.obj")
    _canonical(brick_open_side()).export(OUT / "brick_open_side.ply")
    _canonical(coaster_plane()).export(OUT / "coaster_plane.obj")
    (OUT / "garbage.obj").write_bytes(garbage())


if __name__ == "__main__":
    main()
