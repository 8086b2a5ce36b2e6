"""Regenerate the example mesh files in ``assets/meshes/`` (run once; the outputs are committed).

    python assets/make_meshes.py

- ``wrench.obj``: an open-end wrench in metres (flat handle, ring head with a jaw slot).
- ``flashlight.stl``: a flashlight in millimetres (the manifest scales it by 0.001).
- ``duck.ply``: a rubber-duck toy in metres (body, head and beak spheres).
"""

from __future__ import annotations

from pathlib import Path

import manifold3d as m3
import numpy as np
import trimesh

OUT = Path(__file__).resolve().parent / "meshes"


def _trimesh(m: m3.Manifold) -> trimesh.Trimesh:
    mesh = m.to_mesh()
    return trimesh.Trimesh(np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3], np.asarray(mesh.tri_verts), process=True)


def wrench() -> trimesh.Trimesh:
    """Handle along x (0.13 m), head ring at +x with a 13 mm jaw slot."""
    handle = m3.Manifold.cube((0.13, 0.018, 0.006), center=True).translate((0.065, 0.0, 0.0))
    head = m3.Manifold.cylinder(0.008, 0.018, 0.018, 32, center=True).translate((0.135, 0.0, 0.0))
    slot = m3.Manifold.cube((0.03, 0.013, 0.02), center=True).translate((0.15, 0.0, 0.0))
    tail = m3.Manifold.cylinder(0.006, 0.011, 0.011, 24, center=True)
    return _trimesh((handle + head + tail) - slot)


def flashlight() -> trimesh.Trimesh:
    """Body along z, 24 mm diameter, 110 mm long, with a 36 mm head and a switch; millimetres."""
    body = m3.Manifold.cylinder(110.0, 12.0, 12.0, 40)
    head = m3.Manifold.cylinder(30.0, 13.0, 18.0, 40).translate((0.0, 0.0, 105.0))
    lens_recess = m3.Manifold.cylinder(4.0, 15.0, 15.0, 40).translate((0.0, 0.0, 132.0))
    switch = m3.Manifold.cube((6.0, 8.0, 12.0), center=True).translate((12.0, 0.0, 80.0))
    return _trimesh((body + head + switch) - lens_recess)


def duck() -> trimesh.Trimesh:
    """Body, head and beak blobs, about 9 cm long."""
    body = m3.Manifold.sphere(0.035, 32).scale((1.3, 1.0, 0.8)).translate((0.0, 0.0, 0.028))
    head = m3.Manifold.sphere(0.02, 24).translate((0.028, 0.0, 0.065))
    beak = m3.Manifold.sphere(0.01, 16).scale((1.6, 1.0, 0.5)).translate((0.05, 0.0, 0.062))
    tail = m3.Manifold.sphere(0.012, 16).scale((1.5, 1.0, 0.7)).translate((-0.045, 0.0, 0.045))
    return _trimesh(body + head + beak + tail)


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    wrench().export(OUT / "wrench.obj")
    flashlight().export(OUT / "flashlight.stl")
    duck().export(OUT / "duck.ply")


if __name__ == "__main__":
    main()
