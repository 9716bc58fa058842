site_name: pidrobust
site_description: Robust PID tracking control of robot arms on Pinocchio, with the paper's reproduction
repo_url: https://github.com/pidrobust/pidrobust
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  hooks/

theme:
  name: material
  font: false  # no web fonts: the site reads offline
  features:
    - navigation.sections
    - content.code.copy
  palette:
    primary: indigo

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The paper reproduction: reproduction.md
  - Any URDF arm: any-arm.md
  - To a robot (gain export): export.md
  - Analyses beyond the paper: analyses.md
  - Identify a real arm: identify.md
  - From logs to gains: workflow.md
  - Meshcat view: meshcat.md
  - CLI reference: cli.md
  - API reference: api.md
  - Notebooks:
      - Reproducing the paper: notebooks/01_reproduce_paper.ipynb
      - Meshcat view: notebooks/02_meshcat_view.ipynb
      - Other arms: notebooks/03_other_arms.ipynb
      - Tuning and robustness: notebooks/04_tuning_and_robustness.ipynb
      - Tuning by hand (interactive): notebooks/05_interactive_tuning.ipynb
      - From logs to gains: notebooks/06_from_logs_to_gains.ipynb

hooks:
  - docs/hooks/cli_reference.py
  - docs/hooks/notebook_outputs.py

plugins:
  - search
  # every notebook is executed when the site is built, so its pages show the figures, the tables
  # and the recorded Meshcat views (self-contained iframes that play in the page)
  - mkdocs-jupyter:
      execute: true
      allow_errors: false
      kernel_name: python3
      cache: false  # its cache key ignores the source code: a stale figure would be a wrong one
      include: ["*.ipynb"]
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            # the docstrings' "kp [1/s^2], kv [1/s]: ..." argument lines name several parameters
            # with units at once, which the Google parser cannot map to the signature
            docstring_options:
              warnings: false
            show_source: false
            show_root_heading: true
            members_order: source
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]
            heading_level: 2

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.arithmatex
