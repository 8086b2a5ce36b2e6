# HIT-DLR II anthropomorphic hand (20 joints, 15 actuated DoF).
# Units: metres, kilograms, degrees (converted to radians by the loader), N·m.
# Frames: palm frame +z along the fingers, +y across the palm toward the index/thumb,
# +x out of the palm's inner face. Link frames: +z along the phalanx, +x its palmar
# (inner, flexion) side, +y the flexion axis. Sources and choices: docs/hand.md.
name: hit_dlr2
palm_face_offset: 0.010      # palm inner face plane x = 0.010 m in the palm frame
grasp_centre: [0.045, 0.0, 0.125]   # default of the per-type grasp_centre

contact:
  condim: 4                  # tangential + torsional friction
  cone: elliptic
  friction: [1.0, 0.01, 0.0001]
  solref: [0.004, 1.0]
  solimp: [0.95, 0.99, 0.001, 0.5, 2.0]
  margin: 0.0

palm:
  name: palm
  geoms:
    - {type: box, pos: [-0.005, -0.003, 0.0475], half_size: [0.015, 0.053, 0.0475], mass: 0.74}
    # the fixed thumb base that carries the thumb module in front of the palm
    - {type: capsule, start: [0.000, 0.046, 0.045], end: [0.052, 0.046, 0.075], radius: 0.011, mass: 0.06}

modules:
  dlr_finger:
    # ABD and IN intersect at the finger base (a 2-DoF universal joint): both on the proximal link.
    joints:
      ABD: {axis: [-1, 0, 0], range_deg: [-15, 15], damping: 0.02, armature: 0.0005}
      IN:  {axis: [0, 1, 0],  range_deg: [0, 75],   damping: 0.02, armature: 0.0005}
      OUT: {axis: [0, 1, 0],  range_deg: [0, 75],   damping: 0.02, armature: 0.0005}
      TIP: {axis: [0, 1, 0],  range_deg: [0, 75],   damping: 0.02, armature: 0.0005}
    couplings:
      - {joint: TIP, master: OUT, ratio: 1.0}    # steel linkage, 1:1
    actuators:                                  # force_limit = 10 N x lever arm to the tip (+ margin)
      ABD: {kp: 4.0, force_limit: 0.6}
      IN:  {kp: 6.0, force_limit: 1.1}          # 10 N x 0.107 m
      OUT: {kp: 4.0, force_limit: 0.55}         # 10 N x 0.052 m (drives OUT and, via the linkage, TIP)
    links:
      - name: proximal
        joints: [ABD, IN]
        geoms: [{type: capsule, start: [0, 0, 0], end: [0, 0, 0.055], radius: 0.0095, mass: 0.035}]
      - name: middle
        pos: [0, 0, 0.055]
        joints: [OUT]
        geoms: [{type: capsule, start: [0, 0, 0], end: [0, 0, 0.025], radius: 0.009, mass: 0.017}]
      - name: distal
        pos: [0, 0, 0.025]
        joints: [TIP]
        geoms: [{type: capsule, start: [0, 0, 0], end: [0, 0, 0.0195], radius: 0.0085, mass: 0.018}]
    tip: {link: distal, pos: [0, 0, 0.027]}

fingers:   # thumb first: the order of theta
  - name: thumb
    module: dlr_finger
    pos: [0.0626, 0.0445, 0.0800]
    rpy: [0.0, -0.349066, 3.141593]   # see docs/hand.md: pad toward the palm, tilted 20 deg outward
    joint_overrides:
      ABD: {range_deg: [-57, 57]}
      IN: {range_deg: [-6, 46]}
  - {name: index,  module: dlr_finger, pos: [-0.0025, 0.0368, 0.1087], rpy: [0, 0, 0]}
  - {name: middle, module: dlr_finger, pos: [-0.0037, 0.0100, 0.1190], rpy: [0, 0, 0]}
  - {name: ring,   module: dlr_finger, pos: [-0.0025, -0.0168, 0.1140], rpy: [0, 0, 0]}
  - {name: little, module: dlr_finger, pos: [0.00097, -0.0434, 0.0950], rpy: [0, 0, 0]}

# Per finger [ABD, IN, OUT, TIP] in degrees, TIP = OUT. Changes from the published poses: docs/hand.md.
# grasp_centre (m, palm frame): the point the sample stage puts at p + d a for that type (default: the
# hand-level grasp_centre). Poses and centres tuned in simulation, with the evidence: docs/hand.md.
# key_links: the simulate stage's key-link gate: each entry (a link, or a list = any one of them)
# must touch the object at closure (docs/hand.md, "Key links").
grasp_types:
  parallel_extension:
    grasp_centre: [0.042, 0.031, 0.167]
    open:  {thumb: [-57, -6, 2, 2], index: [0, 2, 2, 2], middle: [0, 2, 2, 2], ring: [0, 2, 2, 2], little: [0, 2, 2, 2]}
    close: {thumb: [-3, 19, 0, 0], index: [0, 10, 0, 0], middle: [-1, 0, 41, 41], ring: [-2, 21, 8, 8], little: [-5, 36, 10, 10]}
    contact_links: [palm, thumb_middle, thumb_distal, index_middle, index_distal, middle_middle, middle_distal,
                    ring_middle, ring_distal, little_middle, little_distal]
    key_links: [[thumb_middle, thumb_distal], [index_middle, index_distal]]
  pen_pinch:
    grasp_centre: [0.059, 0.040, 0.173]   # thumb-index tip midpoint at the close pose
    open:  {thumb: [-57, -6, 2, 2], index: [5, 2, 2, 2], middle: [0, 2, 2, 2], ring: [0, 60, 65, 65], little: [-5, 60, 65, 65]}
    close: {thumb: [5, -6, 35, 35], index: [5, 10, 45, 45], middle: [0, 10, 50, 50], ring: [0, 60, 65, 65], little: [-5, 60, 65, 65]}
    contact_links: [index_distal, middle_middle, thumb_distal]
    key_links: [thumb_distal, index_distal]
  palmar_pinch:
    grasp_centre: [0.060, 0.042, 0.188]   # thumb-index tip midpoint at the close pose
    open:  {thumb: [-57, -6, 2, 2], index: [5, 2, 2, 2], middle: [5, 2, 2, 2], ring: [0, 60, 65, 65], little: [-5, 60, 65, 65]}
    close: {thumb: [3, 6, 20, 20], index: [5, 25, 15, 15], middle: [3, 32, 20, 20], ring: [0, 60, 65, 65], little: [-5, 60, 65, 65]}
    contact_links: [index_distal, thumb_distal]
    key_links: [thumb_distal, index_distal]
  precision_sphere:
    grasp_centre: [0.058, 0.035, 0.178]   # thumb, index, middle tip centroid at the close pose
    open:  {thumb: [-40, -6, 2, 2], index: [15, 2, 2, 2], middle: [5, 2, 2, 2], ring: [-5, 2, 2, 2], little: [-15, 2, 2, 2]}
    close: {thumb: [13, -6, 34, 34], index: [15, 27, 24, 24], middle: [15, 0, 50, 50], ring: [-9, 42, 57, 57], little: [-6, 75, 3, 3]}
    contact_links: [thumb_distal, index_distal, middle_distal, ring_distal, little_distal]
    key_links: [thumb_distal, index_distal, [middle_distal, ring_distal, little_distal]]
  medium_wrap:
    grasp_centre: [0.030, 0.007, 0.116]
    open:  {thumb: [-57, -6, 2, 2], index: [0, 2, 2, 2], middle: [0, 2, 2, 2], ring: [0, 2, 2, 2], little: [0, 2, 2, 2]}
    close: {thumb: [41, -1, 69, 69], index: [-1, 26, 61, 61], middle: [-10, 32, 43, 43], ring: [-14, 40, 67, 67], little: [-10, 30, 59, 59]}
    contact_links: [palm, index_proximal, index_middle, index_distal, middle_proximal, middle_middle, middle_distal,
                    ring_proximal, ring_middle, ring_distal, little_proximal, little_middle, little_distal,
                    thumb_distal]
    key_links: [[thumb_proximal, thumb_middle, thumb_distal],
                [index_proximal, index_middle, index_distal, middle_proximal, middle_middle, middle_distal],
                [ring_proximal, ring_middle, ring_distal, little_proximal, little_middle, little_distal]]
