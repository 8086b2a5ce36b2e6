# The whole pipeline as far as it exists, tiny: a few minutes on 2 cores.
# Run: graspforge run pipelines/smoke.yaml --audit
name: smoke
steps:
  - stage: objects
    params:
      manifest: ../objects_manifest.yaml   # the full 179-object library (about 10 s on 2 cores)
      surface_samples: 1024
  - stage: sample
    inputs: {objects: objects}
    params:
      object_ids: [can_000, hammer_000, ball_000, mug_000, can_007, box_003]  # 3 train, 3 test objects
      num_points: 32
      depths: 3
      depth_step_m: 0.03     # -35, -5, +25 mm: the span of the default 15 depths
      rotations: 4
  - stage: simulate
    inputs: {candidates: sample}
    params:
      chunk_size: 512
  - stage: scene-build
    inputs: {objects: objects}
    params:
      train_scenes: 2
      test_scenes: 1
      objects_per_scene: 3
      object_ids: [can_000, hammer_000, ball_000, mug_000, can_007, box_003]  # the objects with grasps
      block_size: 1
  - stage: render
    inputs: {scenes: scene-build}
    params:
      views: 2
      points: 2000
      camera: {width: 160, height: 120}
  - stage: collide
    inputs: {scenes: scene-build, grasps: simulate}
    params:
      scenes_per_unit: 1
  - stage: label
    inputs: {render: render, collide: collide}
    params:
      scenes_per_unit: 1
  - stage: train
    inputs: {labels: label}
    params:
      epochs: 3
      batch_size: 2
      num_points: 2000
      width: 0.25
      centres: [128, 32]
      object_points: 512
      affordance_points: 128
      grasps_per_view: 4
  - stage: evaluate             # oracle, random and the smoke model (barely trained: SR near 0 is expected)
    inputs: {grasps: collide, views: render, labels: label, model: train}
    params:
      n_boot: 200
      pictures: 2
      protocols: [parallel, sequential]
