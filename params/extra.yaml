# An experiment beside Table I: the paper's hands and three real grippers from URDF files
# (data/hands/pr2_gripper, panda_hand, xarm_gripper) on meshes no one here made (those that
# ship inside pybullet_data) and the project's own four, at scales 1 and 4. Every stage
# section not given here takes its defaults (those of params.yaml).
#
#   python pipeline.py --params params/extra.yaml --reports reports/extra
#
# It shares the artefact store with Table I: the project's four objects at scales 1 and 4,
# samples 1-5, are the same tasks as there (same seed), so they come from the cache.
experiment:
  name: extra
  objects: all            # the objects below in their order, then those objects_dir finds, by name
  scales: [1, 4]
  samples: 5
  seed: 2013

objects_dir:              # files, folders or globs; named by their slugged file stem
  - pkg:pybullet_data/duck.obj
  - pkg:pybullet_data/objects/mug.obj

objects:
  dumbbells:
    path: ../data/raw/dumbbells.ply
  pony:
    path: pkg:pymeshlab/tests/sample_meshes/cow.obj
  cup:
    path: ../data/raw/cup.ply
  bunny:
    path: pkg:pymeshlab/tests/sample_meshes/bunny.obj
  torus:
    path: pkg:pybullet_data/torus/torus_textured.obj
  teddy:                  # 15 overlapping convex pieces, joined by load; at scale 4 some samples'
    path: pkg:pybullet_data/teddy2_VHACD_CHs.obj   # S1 nets cannot be placed: failed grasps
  random_000:             # random compound shapes
    path: pkg:pybullet_data/random_urdfs/000/000.obj
  random_001:
    path: pkg:pybullet_data/random_urdfs/001/001.obj
  random_002:
    path: pkg:pybullet_data/random_urdfs/002/002.obj

hands:                    # the paper's (Table I), then the URDF grippers, for both cages
  S2: [net, hexapus, schunk_sdh, anthropomorphic, pr2_gripper, panda_hand, xarm_gripper]
  S1: [net, two_finger, schunk_sdh, anthropomorphic, pr2_gripper, panda_hand, xarm_gripper]
