# The documentation site: pip install ".[docs]" && mkdocs build --strict (or mkdocs serve).
# The reference blocks are generated (python scripts/docs.py --write) and tested for staleness.
site_name: quadmfc
site_description: MuJoCo testbed for quadrotor position control, the paper's PD and model-free iPD, and more
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - scheme: slate
      toggle:
        icon: material/brightness-4
        name: Light mode
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - User guide:
      - Scenarios: scenarios.md
      - The world: world.md
      - Sensors and actuators: sensors-actuators.md
      - Controllers: controllers.md
      - Learning: learning.md
      - Sweeps: sweeps.md
      - Tuning: tuning.md
      - The report: report.md
      - Reliability: reliability.md
  - Reference:
      - CLI: cli.md
      - Python API: api.md
      - The loop and its signals: loop.md
  - Research notes:
      - Results: results.md
      - The iPD's stability map: stability.md
      - Corrections and modelling choices: research.md
      - Speed: speed.md
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
extra_css:
  - stylesheets/extra.css
hooks:
  - scripts/docs_hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
validation:
  links:
    not_found: warn
    anchors: warn
