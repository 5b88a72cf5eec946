# The documentation site: `make docs` builds it strict (every warning is an error) into site/.
site_name: proact
site_description: Proactive, safe human-robot co-assembly (simulation, studies, reports)
repo_name: proact
strict: true
docs_dir: docs
site_dir: site
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: null  # free-form docstrings (units, shapes, frames in prose)
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Architecture:
      - The control tick: architecture/index.md
      - Design document: architecture/design.md
  - Study guide: studies.md
  - How-to:
      - Bring your own arm (URDF): howto/own-arm.md
      - Your own task graph (YAML): howto/task-graph.md
      - Your own intention predictor: howto/intention-predictor.md
      - Your own safety filter: howto/safety-filter.md
      - Replay your own recorded motion: howto/recorded-motion.md
      - Studies on a Dask cluster: howto/dask.md
  - Reference:
      - Command line: reference/cli.md
      - Errors: reference/errors.md
      - API: reference/api.md
