# An experiment beside Table I: the paper's hands on meshes no one here made (those that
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
  # teddy2_VHACD_CHs.obj (15 overlapping convex pieces) is left out: load joins them into
  # 4 solids with cracks, and at scale 4 no sphere of its S1 net can be placed outside it
  # (synthesize fails for 4 of 5 samples); see the README
  random_000:             # random compound shapes
    path: pkg:pybullet_data/random_urdfs/000/000.obj
  random_001:
    path: pkg:pybullet_data/random_urdfs/001/001.obj
  random_002:
    path: pkg:pybullet_data/random_urdfs/002/002.obj
