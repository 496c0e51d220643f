# The documentation site: docs/ as pages, and an API reference rendered from the
# docstrings (mkdocstrings). `make docs` builds it into site/ in strict mode, so a
# broken link or reference fails the build; tests/test_docs.py builds it too.
site_name: patrol
site_description: Fast, reproducible multi-agent patrolling (Santana et al., AAMAS 2004)
docs_dir: docs
site_dir: site
# The docstrings' Sphinx roles (:func:`x`) shown as code.
hooks:
  - docs/_hooks/roles.py
exclude_docs: |
  _hooks/
# The built-in readthedocs theme: nothing to install beyond mkdocs itself.
theme:
  name: readthedocs
  navigation_depth: 3

nav:
  - Home: index.md
  - Python API: python-api.md
  - API reference: reference.md
  - Reading the figures: reading-figures.md
  - Adding a strategy: adding-a-strategy.md
  - Architecture: architecture.md
  - Performance: performance.md
  - Models and baselines:
      - The learners (BBLA, GBLA): learners.md
      - "The graph-neural patroller (gnn)": neural.md
      - Honest baselines: baselines.md
      - gbs and cbls against patrolling_sim: field-check.md
  - Studies:
      - The readings study: readings.md
      - "A world like the robots'": robots-world.md
      - "Notes: reproduction": reproduction-notes.md
      - "Notes: readings": readings-notes.md
      - "Notes: beyond the paper": beyond-notes.md
      - "Notes: dynamic worlds": dynamic-notes.md
      - "Notes: dynamic worlds, robots": dynamic-robots-notes.md
      - "Notes: the published rankings": rankings-notes.md

validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn

markdown_extensions:
  - toc:
      permalink: true
  - admonition
  - tables
  - fenced_code

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            heading_level: 2
            filters: ["!^_"]
