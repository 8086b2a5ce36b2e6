# The paper's dataset (§IV-A) for the stages that exist: 179 objects; 512 points x 15 depths
# x 24 rotations x 5 grasp types = 921,600 candidates per object (165M in all); the default
# simulation protocol (docs/simulate.md). Plan it first:
#   graspforge run pipelines/paper.yaml --dry-run
# then run it on a cluster (docs/pipelines.md, pipelines/slurm/).
name: paper
steps:
  - stage: objects
    params:
      manifest: ../objects_manifest.yaml
      surface_samples: 4096
  - stage: sample
    inputs: {objects: objects}
    params:
      num_points: 512
      depths: 15
      depth_step_m: 0.005
      rotations: 24
  - stage: simulate
    inputs: {candidates: sample}
    params: {}
  - stage: scene-build           # §IV-B: 5,000 training scenes of 10 objects (+100 test scenes of held-out objects)
    inputs: {objects: objects}
    params:
      train_scenes: 5000
      test_scenes: 100
      objects_per_scene: 10
  - stage: render                # §IV-B: 4 RGB-D views per scene, 40,000-point clouds
    inputs: {scenes: scene-build}
    params:
      views: 4
      points: 40000
      camera: {width: 640, height: 480, fovy_deg: 45.0}
  - stage: collide               # §IV-B scene grasp transformation: every valid grasp into every scene, collision-filtered
    inputs: {scenes: scene-build, grasps: simulate}
    params: {}
  - stage: label                 # §IV-B point cloud labelling: KD-tree, r = 5 mm
    inputs: {render: render, collide: collide}
    params: {}
  - stage: train                 # §V, §VI-A: Adam lr 0.01 halved every 10 epochs, batch 8, 100 epochs, 40K points
    inputs: {labels: label}
    params:
      device: auto
  - stage: evaluate              # §VI-B/C: test scenes, two best grasps per object, lift 20 cm within 1,000 steps
    inputs: {grasps: collide, views: render, labels: label, model: train}
    params: {}
