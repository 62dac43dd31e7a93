# The documentation site: `make docs` builds it into site/; `make test` runs
# `mkdocs build --strict`, so a broken link, a missing anchor or a docstring that
# mkdocstrings cannot render fails CI.
site_name: rtla — Reach Task Learning Algorithm
site_description: A robot arm learns to reach without inverse kinematics
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  not_found: warn

markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: false
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false

nav:
  - Home: index.md
  - The mathematics: math.md
  - Command line: cli.md
  - Python API: api.md
  - The core: core.md
  - PDFF: pdff.md
  - Goal babbling: babbling.md
  - Reach task models: rtm.md
  - Spatial arms: spatial.md
  - Dynamics: dynamics.md
  - Robot output: robot.md
  - Self-collision: collision.md
  - The 3-D viewer: view.md
  - Architecture: architecture.md
  - Reliability: reliability.md
  - Performance and peers: performance.md
  - Measured results:
      - Core: benchmarks/core.md
      - PDFF: benchmarks/pdff.md
      - Goal babbling: benchmarks/babble.md
      - Reach task models: benchmarks/rtm.md
      - Spatial arms: benchmarks/spatial.md
      - MuJoCo: benchmarks/mujoco.md
      - Models in MuJoCo: benchmarks/dynamic.md
      - Closed loop in MuJoCo: benchmarks/closed_loop.md
      - Query time: benchmarks/query.md
      - Babbling in MuJoCo: benchmarks/dynamic_babble.md
      - Robot limits: benchmarks/limits.md
      - Autodiff: benchmarks/autodiff.md
      - Self-collision: benchmarks/collision.md
      - Faults: benchmarks/faults.md
      - The viewer: benchmarks/view.md
      - Peers (issue 11): benchmarks/peers.md
      - Goals files: benchmarks/goals_io.md
      - Hostile input: benchmarks/hostile.md
  - API reference:
      - rtla: reference/rtla.md
      - rtla.arms: reference/rtla.arms.md
      - rtla.rollout: reference/rtla.rollout.md
      - rtla.task: reference/rtla.task.md
      - rtla.pibb: reference/rtla.pibb.md
      - rtla.solve: reference/rtla.solve.md
      - rtla.sampling: reference/rtla.sampling.md
      - rtla.babbling: reference/rtla.babbling.md
      - rtla.rtm: reference/rtla.rtm.md
      - rtla.evaluate: reference/rtla.evaluate.md
      - rtla.execute: reference/rtla.execute.md
