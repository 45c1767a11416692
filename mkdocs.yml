# The g1fall docs site: `make docs` builds it into build/site/ with every warning an error (broken links, anchors,
# pages missing from the nav, docstrings griffe cannot parse); `.venv/bin/mkdocs serve` previews it.
site_name: g1fall
site_description: Train, tune and benchmark self-protective falling policies for the Unitree G1 humanoid in MuJoCo
docs_dir: docs
site_dir: build/site        # build/ is gitignored
strict: true
exclude_docs: |
  hooks/
hooks:
  - docs/hooks/repo_files.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      toggle: {icon: material/brightness-7, name: Dark mode}
    - scheme: slate
      toggle: {icon: material/brightness-4, name: Light mode}

nav:
  - Home: index.md
  - Use it:
      - The benchmark and its files: benchmark.md
      - Training: training.md
      - Tuning: tuning.md
      - Beyond one machine (Ray): cluster.md
      - Deployment and the robot-side interface: deployment.md
      - On the robot (g1fall deploy, sim-bridge): robot.md
      - Python API: python-api.md
  - The benchmark world:
      - World, scenarios and metrics: world.md
  - Results:
      - The shipped policy: results.md
      - Robustness: robustness.md
      - Speed: speed.md
  - Method:
      - Deviations from the paper: deviations.md
      - Architecture: architecture.md
  - API reference:
      - g1fall.bench: api/bench.md
      - g1fall.learn: api/learn.md
      - g1fall.contract: api/contract.md
      - g1fall.sim: api/sim.md
  - Experiment record: experiments.md
  - Development: development.md

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            filters: ["!^_"]
            members_order: source
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
