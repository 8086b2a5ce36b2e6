# A CPU-mini benchmark: a small dataset built by the real stages, a model trained on it on 2 CPU cores
# (at most an hour), evaluated against the random and oracle baselines on unseen test-split objects.
# Run: graspforge run pipelines/cpu-mini.yaml   (figures and timings: README "cpu-mini benchmark", BENCHMARKS.md)
name: cpu-mini
steps:
  - stage: objects
    params:
      manifest: ../objects_manifest.yaml
      surface_samples: 1024
  - stage: sample
    inputs: {objects: objects}
    params:
      object_ids: [ball_000, ball_001, ball_002, can_000, can_001, can_002, cup_000, cup_001, cup_002,
                   toy_000, toy_001, toy_002, box_000, box_001, mug_001, mug_002, bottle_000, jar_000,  # 18 train
                   ball_005, can_007, cup_004, cup_007, toy_005, box_003, mug_000, bottle_005]          # 8 test
      num_points: 96         # 48 before 2026-12-24: label coverage of the object points (#30)
      depths: 3
      depth_step_m: 0.03     # -35, -5, +25 mm
      rotations: 4
  - stage: simulate
    inputs: {candidates: sample}
    params:
      chunk_size: 512
  - stage: scene-build
    inputs: {objects: objects}
    params:
      train_scenes: 300     # 540 training + 60 validation views: 3x the data of 100 scenes, ~3x the train step
      test_scenes: 16       # the first 8 are the 8 of a 100 + 8 build (a scene derives from its index only)
      objects_per_scene: 4
      object_ids: [ball_000, ball_001, ball_002, can_000, can_001, can_002, cup_000, cup_001, cup_002,
                   toy_000, toy_001, toy_002, box_000, box_001, mug_001, mug_002, bottle_000, jar_000,
                   ball_005, can_007, cup_004, cup_007, toy_005, box_003, mug_000, bottle_005]
      block_size: 8
  - stage: render
    inputs: {scenes: scene-build}
    params:
      views: 2
      points: 8192
      camera: {width: 320, height: 240}
      crop: {size_m: 0.6}    # the objects' drop area (|x|, |y| <= 0.26 m): 3x the object points of the 1 m cube
  - stage: collide
    inputs: {scenes: scene-build, grasps: simulate}
    params:
      scenes_per_unit: 8
  - stage: label
    inputs: {render: render, collide: collide}
    params:
      scenes_per_unit: 8
  - stage: train                 # about 35-40 minutes on 2 CPU cores (BENCHMARKS.md "cpu-mini")
    inputs: {labels: label}
    params:
      epochs: 12
      batch_size: 4
      lr_halve_every: 4
      num_points: 8192
      width: 0.5
      centres: [512, 128, 32, 8]
      object_points: 1024
      affordance_points: 256
      grasps_per_view: 2
      device: cpu
  - stage: evaluate              # model (mu 0, 0.1, 0.5; with and without optimisation) vs random vs oracle
    inputs: {grasps: collide, views: render, labels: label, model: train}
    params:
      n_boot: 1000
      pictures: 2
