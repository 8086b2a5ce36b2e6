# Nightly evaluation on a fixed, versioned test set with a fixed seed (docs/evaluate.md "Nightly gate").
# The test set is the objects manifest at this commit (its test split), scene seeds derive from
# scene-build's seed and index, so every night evaluates the very same scenes; only a changed
# dataset, model or protocol changes the numbers.
# Run, then gate (exit 7 on a regression; docs/evaluate.md):
#   graspforge run pipelines/nightly-eval.yaml
#   graspforge evaluate --views render:latest --seed 20261213 --protocols parallel --protocols sequential \
#     --compare evaluate:<reference id> --max-drop 2.0
name: nightly-eval
steps:
  - stage: objects
    params:
      manifest: ../objects_manifest.yaml
      surface_samples: 1024
  - stage: sample
    inputs: {objects: objects}
    params:
      num_points: 64
      depths: 3
      depth_step_m: 0.03
      rotations: 8
  - stage: simulate
    inputs: {candidates: sample}
    params:
      chunk_size: 512
  - stage: scene-build
    inputs: {objects: objects}
    params:
      train_scenes: 0
      test_scenes: 20
      objects_per_scene: 5
      seed: 20261213
  - stage: render
    inputs: {scenes: scene-build}
    params:
      views: 1
  - stage: collide
    inputs: {scenes: scene-build, grasps: simulate}
    params: {}
  - stage: evaluate
    inputs: {grasps: collide, views: render}
    params:
      seed: 20261213
      protocols: [parallel, sequential]
      max_drop: 2.0
