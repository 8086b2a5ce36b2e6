"""Surface meshes of the hand's primitives (link frames), shared by the torch layer and rendering."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from graspforge.hand.spec import GeomSpec, HandSpec


def primitive_mesh(g: GeomSpec, resolution: int = 12, spacing: float = 0.006) -> trimesh.Trimesh:
    """Triangle mesh of one primitive in its link's frame (metres).

    ``resolution``: segments around a capsule/sphere; ``spacing``: max edge length of a box's
    faces (metres) after subdivision.
    """
    if g.type == "capsule":
        mesh = trimesh.creation.capsule(height=g.length, radius=g.radius, count=[resolution, resolution // 2 + 1])
        mesh.apply_transform(_frame(g))
    elif g.type == "box":
        mesh = trimesh.creation.box(extents=2.0 * np.asarray(g.half_size))
        verts, faces = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=spacing)
        mesh = trimesh.Trimesh(verts, faces, process=True)
        mesh.apply_translation(g.pos)
    else:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=g.radius)
        mesh.apply_translation(g.pos)
    return mesh


def _frame(g: GeomSpec) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = g.rotation
    t[:3, 3] = g.centre
    return t


@dataclass(frozen=True)
class HandSurface:
    """The hand's surface as one vertex set with per-vertex link ids (link frames).

    vertices, normals: (V, 3) float64, metres / unit, in the frame of link ``vertex_link[v]``.
    faces: (F, 3) int64 into vertices. vertex_link: (V,) int64.
    """

    vertices: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    vertex_link: np.ndarray

    def contact_vertices(self, hand: HandSpec, grasp_type: str, min_inner: float = 0.2) -> np.ndarray:
        """(K,) int64 indices of the vertices on the inner (palmar, link +x) side of the grasp
        type's contact links (paper Fig. 4a)."""
        links = [hand.link_index(n) for n in hand.contact_links(grasp_type)]
        mask = np.isin(self.vertex_link, links) & (self.normals[:, 0] > min_inner)
        return np.flatnonzero(mask)


def hand_surface(hand: HandSpec, resolution: int = 12, spacing: float = 0.006) -> HandSurface:
    """Sample every link's primitives into one surface (see ``primitive_mesh``)."""
    verts, normals, faces, link_of = [], [], [], []
    offset = 0
    for li, link in enumerate(hand.links):
        for g in link.geoms:
            mesh = primitive_mesh(g, resolution, spacing)
            verts.append(np.asarray(mesh.vertices))
            normals.append(np.asarray(mesh.vertex_normals))
            faces.append(np.asarray(mesh.faces) + offset)
            link_of.append(np.full(len(mesh.vertices), li))
            offset += len(mesh.vertices)
    return HandSurface(
        vertices=np.concatenate(verts), normals=np.concatenate(normals),
        faces=np.concatenate(faces).astype(np.int64), vertex_link=np.concatenate(link_of).astype(np.int64),
    )
