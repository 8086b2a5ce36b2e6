# Imperfect "third-party" household meshes (made by assets/make_imported.py): each has a defect that
# real scans and CAD exports have. The objects stage repairs the first nine (docs/objects_manifest.md,
# "Imported meshes"); the plane and the garbage file cannot be solids and are refused, so build with
#     graspforge objects --manifest assets/imported_manifest.yaml --skip-invalid
version: 1

objects:
  - id: mug_rim_hole                 # scan missed a patch of the rim: an open hole
    mesh: imported/mug_rim_hole.obj
    density: 500.0
    friction: 0.8
    category: mug
    split: test
    affordance:                      # the C handle at +x
      center: [0.058, 0.0, 0.05]
      extents: [0.03, 0.016, 0.06]
  - id: can_no_cap                   # exported without its top cap: 80 open edges; millimetres
    mesh: imported/can_no_cap.stl
    scale: 0.001
    density: 500.0
    friction: 0.8
    category: can
    split: test
  - id: brick_crack                  # seam vertices 0.05 mm apart, never merged: a crack
    mesh: imported/brick_crack.ply
    density: 500.0
    friction: 0.8
    category: toy
    split: test
  - id: bottle_messy                 # duplicated and zero-area faces, every other face flipped
    mesh: imported/bottle_messy.obj
    density: 500.0
    friction: 0.8
    category: bottle
    split: test
  - id: jar_two_shells               # body and lid as two overlapping closed shells
    mesh: imported/jar_two_shells.obj
    density: 500.0
    friction: 0.8
    category: jar
    split: test
  - id: blocks_shared_edge           # two blocks touching along one edge: non-manifold edges
    mesh: imported/blocks_shared_edge.stl
    density: 500.0
    friction: 0.8
    category: box
    split: test
  - id: tin_no_lid                   # a wide, short tin exported without its lid: 64 open edges; millimetres
    mesh: imported/tin_no_lid.stl
    scale: 0.001
    density: 500.0
    friction: 0.8
    category: can
    split: test
  - id: mug_open_rim                 # 2 mm walls, rim missing: the wall open between its two sides
    mesh: imported/mug_open_rim.obj
    density: 500.0
    friction: 0.8
    category: mug
    split: test
    affordance:                      # the ring handle at +x
      center: [0.06, 0.0, 0.06]
      extents: [0.03, 0.014, 0.07]
  - id: brick_open_side              # a toy brick with one side face missing
    mesh: imported/brick_open_side.ply
    density: 500.0
    friction: 0.8
    category: toy
    split: test
  - id: coaster_plane                # a single plane: no volume, refused
    mesh: imported/coaster_plane.obj
    density: 500.0
    friction: 0.8
    category: coaster
    split: test
  - id: garbage                      # random bytes: not a mesh, refused
    mesh: imported/garbage.obj
    density: 500.0
    friction: 0.8
    category: unknown
    split: test
