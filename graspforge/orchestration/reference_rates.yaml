# Core-seconds per work item of each stage, measured with the project (BENCHMARKS.md's current figures).
# `run --dry-run` uses a stage's rate from here when the workspace has no measured run of that stage:
# the rate whose `params` the step's config has (the configuration it was measured at), else the
# stage's first. `item` is the stage's work_item.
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
    seconds_per_item: 0.006527      # 153.2 candidates/s/core on the paper's grid beside d202056 (simulate code_version 14)
    item: candidate
    machine: 2 cores, 24 GiB, no GPU
    date: "2026-12-24"
    commit: "e3a431e"
    command: python bench/against_reference.py --reference d202056 --bench simulate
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
  # 722 s process CPU (2 torch threads; 478.5 s wall) of cpu-mini's from-scratch train step over
  # 10 epochs x 180 training views = 1,800 view passes; its 20 validation views' forward passes each
  # epoch are in the figure.
  - stage: train
    seconds_per_item: 0.4011
    item: view pass
    measured_at: "cpu-mini's network: 8,192 points, width 0.5, centres 512/128/32/8"
    params: {num_points: 8192, width: 0.5, centres: [512, 128, 32, 8]}
    machine: 2 cores, 24 GiB, no GPU (quiet)
    date: "2026-12-23"
    commit: "8b8c08b"
    command: graspforge run pipelines/cpu-mini.yaml -j 2 (train:435abd7c, empty workspace)
  # The paper's network: cpu-mini's 0.4011 s x 10.3, its step's CPU per view pass over cpu-mini's
  # network's on cpu-mini's views, 1 torch thread: 2.645 / 0.273 s and 2.689 / 0.243 s in two runs of
  # the command (medians of 2 rounds; load about 4), pooled 2.667 / 0.258 s. Points alone (40,000 at
  # width 0.5) cost 3.5-3.9 x, width 1 alone 1.8-2.1 x: not points x width squared (19.5 x).
  - stage: train
    seconds_per_item: 4.13
    item: view pass
    measured_at: "the paper's network: 40,000 points, width 1, centres 1024/256/64/16, 16 grasps per view (cpu-mini's rate x 10.3)"
    params: {num_points: 40000, width: 1.0, centres: [1024, 256, 64, 16]}
    machine: 2 cores, 24 GiB, no GPU (shared, load about 4)
    date: "2026-12-23"
    commit: "f4ddddc"
    command: python bench/train_step.py --workspace /tmp/cmfresh --labels label:d85d141e
  # 283.9 s summed unit seconds (each a worker's wall, 2 workers) of cpu-mini's from-scratch evaluate
  # over its 576 attempt slots: 8 test scenes x 4 objects x 2 per object x 9 parallel variants (oracle,
  # labels, random, model at 3 mu x with/without optimisation); 460 attempts ran.
  - stage: evaluate
    seconds_per_item: 0.4929
    item: attempt slot
    measured_at: "cpu-mini's model (8,192 points, width 0.5), top_k 50, execute_theta false"
    machine: 2 cores, 24 GiB, no GPU (quiet)
    date: "2026-12-23"
    commit: "8b8c08b"
    command: graspforge run pipelines/cpu-mini.yaml -j 2 (evaluate:79b0fcdb, empty workspace)
