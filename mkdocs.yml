site_name: geocage
site_description: Caging complex objects with geodesic balls (Zarubin et al., IROS 2013), as a cached pipeline
docs_dir: docs
site_dir: site
theme:
  name: mkdocs
strict: true
# links to files outside docs/ (reports/, data/raw/README.md, ...) resolve and are copied into the site
hooks:
  - docs/hooks.py
exclude_docs: |
  hooks.py
  __pycache__/
validation:
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Set-up: setup.md
  - The pipeline and its cache: pipeline-and-cache.md
  - Your own objects: objects.md
  - The scores: scores.md
  - Grasps and the physics test: grasps-and-physics.md
  - The caging certificate: certificate.md
  - The hands: hands.md
  - Recordings: recordings.md
  - Parallel and distributed runs: parallel.md
  - Reproducibility: reproducibility.md
  - Table I, reproduced: table1.md
  - Beyond Table I: beyond-table1.md
  - Measured figures: measured-figures.md
