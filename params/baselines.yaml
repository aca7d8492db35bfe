# Does the ranking matter? The paper's four objects and scales, K = 5, every hand and cage,
# the best three centres of five rankings: the scores' own (holdable, the default, and the
# paper's) and three baselines that ignore them (random, random_holdable, local:
# geocage/scores/candidates.py). Every stage section not given here takes its defaults
# (those of params.yaml).
#
#   python pipeline.py --params params/baselines.yaml --reports reports/baselines --no-recordings
#
# It shares the artefact store with Table I: samples 1-5 are Table I's noisy meshes (same
# seed), and rank 1 of holdable and of paper are Table I's tasks and those of the ranking
# ablation (scores.ranking: paper), so they come from the cache.
experiment:
  name: baselines
  objects: [dumbbells, pony, cup, bunny]
  scales:
    dumbbells: [1, 4, 8]
    pony: [1, 4, 8]
    cup: [1, 4, 8]
    bunny: [1, 3, 8]
  samples: 5
  seed: 2013

objects:
  dumbbells:
    path: ../data/raw/dumbbells.ply
  pony:
    path: pkg:pymeshlab/tests/sample_meshes/cow.obj
  cup:
    path: ../data/raw/cup.ply
  bunny:
    path: pkg:pymeshlab/tests/sample_meshes/bunny.obj

hands:
  S2: [net, hexapus, schunk_sdh, anthropomorphic]
  S1: [net, two_finger, schunk_sdh, anthropomorphic]

synthesize:
  rankings: [holdable, paper, random, random_holdable, local]
  candidates: 3
