site_name: pinadapt
site_description: Robust adaptive control (Xu & Ioannou) of robot arms with unknown dynamics, on Pinocchio
docs_dir: docs
strict: true
exclude_docs: |
  generate.py
  griffe_sphinx_roles.py
  generated/*.md
  generated/*.txt
  generated/*.json
  generated/*.csv
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: material
  font: false  # system fonts: the site loads nothing from a CDN (MathJax is vendored too)
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
    - search.highlight
markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - footnotes
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: [docs/generated]
      check_paths: true
extra_javascript:
  - javascripts/mathjax.js
  - javascripts/mathjax/tex-svg-full.js  # vendored MathJax 3 (docs/javascripts/mathjax/README.txt): no CDN
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_submodules: false
            members_order: source
            merge_init_into_class: true
            heading_level: 2
            extensions:
              - docs/griffe_sphinx_roles.py
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - One call for any arm: setup.md
  - The control law: control-law.md
  - Bounds and design: bounds-and-design.md
  - Sampled-data control: sampled-data.md
  - Actuators and conditioning: actuators.md
  - A real loop: real-loop.md
  - Other arms: other-arms.md
  - Gallery: gallery.md
  - MuJoCo as the plant: mujoco.md
  - Robustness campaigns: robustness.md
  - Baselines and comparison: baselines.md
  - Performance: performance.md
  - Real time: realtime.md
  - Guarantees (errors, outputs, locking): guarantees.md
  - Design decisions: design-decisions.md
  - Dependencies: dependencies.md
  - Layout: layout.md
  - API reference:
      - api/index.md
      - pinadapt and errors: api/top-level.md
      - control: api/control.md
      - plant: api/plant.md
      - trajectories: api/trajectories.md
      - design: api/design.md
      - sim: api/sim.md
      - deploy: api/deploy.md
      - baselines: api/baselines.md
      - realtime: api/realtime.md
      - viz: api/viz.md
      - studies: api/studies.md
      - cli: api/cli.md
