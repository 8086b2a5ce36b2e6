# graspforge object library: 179 rigid, watertight household objects sharing one density
# and friction (paper SIV-A): 103 carry an affordance box, 76 are "unknown", 18 are held
# out as the test split. Schema: docs/objects_manifest.md
version: 1

objects:
  - id: wrench_scan
    mesh: assets/meshes/wrench.obj
    scale: 1.0
    density: 500.0
    friction: 0.8
    category: wrench
    split: train
    affordance:                      # the flat handle; metres, mesh frame after scaling
      center: [0.06, 0.0, 0.0]
      extents: [0.10, 0.022, 0.010]
      rotation: [1.0, 0.0, 0.0, 0.0] # quaternion w, x, y, z (box axes -> mesh frame)
  - id: flashlight_scan
    mesh: assets/meshes/flashlight.stl
    scale: 0.001                     # the file is in millimetres
    density: 500.0
    friction: 0.8
    category: flashlight
    split: train
    affordance:                      # the barrel below the head
      center: [0.0, 0.0, 0.05]
      extents: [0.028, 0.028, 0.09]
  - id: duck_scan
    mesh: assets/meshes/duck.ply
    density: 500.0
    friction: 0.8
    category: toy
    split: train

procedural:
  seed: 0
  density: 500.0                     # kg/m^3
  friction: 0.8
  test_count: 18                     # stratified over categories
  categories:                        # generator name: instance count, affordance box or unknown
    mug: {count: 16, affordance: true}
    pan: {count: 10, affordance: true}
    hammer: {count: 13, affordance: true}
    screwdriver: {count: 13, affordance: true}
    knife: {count: 12, affordance: true}
    spatula: {count: 11, affordance: true}
    clamp: {count: 12, affordance: true}
    drill: {count: 14, affordance: true}
    cup: {count: 9, affordance: false}
    bowl: {count: 9, affordance: false}
    bottle: {count: 10, affordance: false}
    can: {count: 8, affordance: false}
    box: {count: 9, affordance: false}
    jar: {count: 7, affordance: false}
    ball: {count: 7, affordance: false}
    toy: {count: 9, affordance: false}
    pen: {count: 7, affordance: false}
