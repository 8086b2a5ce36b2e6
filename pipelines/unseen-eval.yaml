# The evaluation on scenes and objects nobody tunes on: every test-split object of the default library
# (18, none of them trained on), at cpu-mini's grid, in 8 test scenes of 4 objects drawn with another seed
# than cpu-mini's. The oracle, the labels and random run; a model evaluates on it with
#   graspforge evaluate --grasps collide:<this run's id> --views render:<id> --labels label:<id> --model train:<id>
# Run: graspforge run pipelines/unseen-eval.yaml   (figures: BENCHMARKS.md "evaluate")
name: unseen-eval
steps:
  - stage: objects
    params:
      manifest: ../objects_manifest.yaml
      surface_samples: 1024
  - stage: sample
    inputs: {objects: objects}
    params:
      object_ids: [ball_005, bottle_005, bowl_000, box_003, can_007, clamp_001, cup_004, cup_007, drill_003,
                   hammer_011, jar_001, knife_003, mug_000, pan_004, pen_001, screwdriver_007, spatula_001, toy_005]
      num_points: 96         # cpu-mini's (48 before 2026-12-24)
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
      train_scenes: 0
      test_scenes: 8
      objects_per_scene: 4
      object_ids: [ball_005, bottle_005, bowl_000, box_003, can_007, clamp_001, cup_004, cup_007, drill_003,
                   hammer_011, jar_001, knife_003, mug_000, pan_004, pen_001, screwdriver_007, spatula_001, toy_005]
      block_size: 8
      seed: 20261223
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
  - stage: evaluate
    inputs: {grasps: collide, views: render, labels: label}
    params:
      n_boot: 1000
      pictures: 2
