# The documentation site: `make docs` (or `.venv/bin/python -m mkdocs build --strict`) -> site/.
# tests/test_docs.py builds it with warnings as errors, so a renamed function that a page names
# through `::: rearrange...` or a `[text][rearrange...]` cross-reference breaks the build.
site_name: rearrange
site_description: Feature-based multi-action tabletop rearrangement (PUSH / GRASP / PLACE deep Q-learning) on TorchRL and ManiSkill3
docs_dir: docs
site_dir: site
use_directory_urls: false
strict: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
exclude_docs: |
  figures/*.py

theme:
  name: mkdocs
  navigation_depth: 3

nav:
  - Home: index.md
  - Conventions: conventions.md
  - Architecture: architecture.md
  - API: api.md
  - Scene files: scenes.md
  - Paper to code: paper-to-code.md
  - Reproduction: reproduction.md
  - Earlier recipes: history.md
  - Ablations: ablations.md
  - Scaling out: scaling.md
  - Reusing the modules: reuse.md
  - Troubleshooting: troubleshooting.md

markdown_extensions:
  - toc:
      permalink: true
  - admonition
  - tables
  - attr_list
  - pymdownx.superfences

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          # static analysis (griffe): nothing is imported, so the build needs neither ManiSkill nor torch
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              # some docstrings document several parameters on one line ("color ... grasp_pixel: as forward")
              warn_unknown_params: false
              # types live in the signatures; "Args:" entries carry shapes and meaning only
              warn_missing_types: false
            show_root_heading: true
            show_root_full_path: false
            show_symbol_type_heading: true
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            heading_level: 3
