# Core-seconds per work item of each stage, measured with the project (BENCHMARKS.md's current figures).
# `run --dry-run` uses a stage's rate from here when the workspace has no measured run of that stage.
# machine: the project's machine kind (2 cores, 24 GiB, no GPU) unless it says otherwise.
rates:
  - stage: objects
    seconds_per_item: 0.1218        # 179-object default library, cold coacd cache: 10.9 s wall on 2 cores
    item: object
    machine: 2 cores, 24 GiB, no GPU
    date: "2026-12-12"
    commit: "4242828"
    command: time graspforge -w /tmp/ws objects
  - stage: sample
    seconds_per_item: 1.9686e-5     # 50,797 candidates/s/core at the paper's 512 x 15 x 24 x 5
    item: candidate
    machine: 2 cores, 24 GiB, no GPU
    date: "2026-12-12"
    commit: "4242828"
    command: python bench/sample.py
  - stage: simulate
    seconds_per_item: 0.019305      # 51.8 candidates/s/core on the paper's grid, run alone (simulate code_version 11)
    item: candidate
    machine: 2 cores, 24 GiB, no GPU
    date: "2026-12-15"
    commit: "9f5b1b5"
    command: python bench/against_reference.py --bench simulate --alone --rounds 1
  - stage: scene-build
    seconds_per_item: 0.155         # a scene of 10 objects: draw, drop, settle, write
    item: scene
    machine: 2 cores, 24 GiB, no GPU (shared, load about 10)
    date: "2026-12-13"
    commit: "a011e3c"
    command: python bench/scenes.py --scenes 64
  - stage: render
    seconds_per_item: 0.235         # a 640 x 480 view, 40,000 points, the whole stage on 2 workers
    item: view
    machine: 2 cores, 24 GiB, no GPU (shared, load about 9)
    date: "2026-12-13"
    commit: "8bad308"
    command: python bench/render.py --scenes 12 --cpu-scenes 4
  - stage: collide
    seconds_per_item: 26.6          # the paper projection: 5.8e9 checks for 5,000 scenes in 37 core-hours
    item: scene
    machine: 2 cores, 24 GiB, no GPU (shared)
    date: "2026-12-13"
    commit: "1209a0d"
    command: python bench/collide.py
  - stage: label
    seconds_per_item: 0.0478        # a 40,000-point view at 836,598 points/s/core through the stage
    item: view
    machine: 2 cores, 24 GiB, no GPU (shared, load about 8)
    date: "2026-12-13"
    commit: "5920886"
    command: python bench/label.py --objects 6 --points 64 --scenes 2
  - stage: train
    seconds_per_item: 528.0         # one model of pipelines/cpu-mini.yaml: 10 epochs, 450 steps, process CPU
    item: model
    machine: 2 cores, 24 GiB, no GPU
    date: "2026-12-14"
    commit: "1d4ee57"
    command: graspforge run pipelines/cpu-mini.yaml
  - stage: evaluate
    seconds_per_item: 27.6          # pipelines/cpu-mini.yaml: 8 test scenes, 475 attempts, 110.4 s wall on 2 cores
    item: scene
    machine: 2 cores, 24 GiB, no GPU
    date: "2026-12-14"
    commit: "1d4ee57"
    command: graspforge run pipelines/cpu-mini.yaml
