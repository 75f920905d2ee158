# The docs site: `pip install ".[docs]"`, then `mkdocs serve` (or `mkdocs build`,
# and open site/index.html). tests/test_docs_site.py builds it with --strict.
site_name: pmlrs
site_description: Piecewise multi-linear models and PML-based feedback-linearization tracking controllers, with a Rust core
docs_dir: docs
# Plain file links (page.html), so the built site also reads from disk (file://).
use_directory_urls: false
exclude_docs: |
  design/

theme:
  name: material
  font: false  # the system's fonts: no web fonts to fetch
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - toc.follow
    - content.code.copy
    - search.highlight
  palette:
    - media: "(prefers-color-scheme: light)"
      scheme: default
      primary: indigo
      toggle:
        icon: material/weather-night
        name: Dark mode
    - media: "(prefers-color-scheme: dark)"
      scheme: slate
      primary: indigo
      toggle:
        icon: material/weather-sunny
        name: Light mode

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Coming from scipy: coming-from-scipy.md
  - How it works: how-it-works.md
  - Coming from python-control: coming-from-python-control.md
  - The mathematics (SPEC): spec.md
  - Conventions: conventions.md
  - Sweeps: sweeps.md
  - Performance: performance.md
  - Examples: examples.md
  - API reference:
      - pmlrs: api/pmlrs.md
      - pmlrs.references: api/references.md
      - pmlrs.disturbances: api/disturbances.md
      - pmlrs.gains: api/gains.md
      - pmlrs.grids: api/grids.md
      - pmlrs.fitting: api/fitting.md
      - pmlrs.sweeps: api/sweeps.md
      - pmlrs.control: api/control.md
      - pmlrs.plots: api/plots.md
      - pmlrs.animation: api/animation.md
      - pmlrs.symbolic: api/symbolic.md
      - pmlrs.plants: api/plants.md
      - pmlrs.io: api/io.md

hooks:
  - scripts/docs_site/hooks.py

plugins:
  - search
  # Search and navigation that work from file:// too.
  - offline
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          # The Python sources are read from the tree; the compiled core's
          # signatures from its stub (python/pmlrs/_core.pyi) and its docstrings
          # from the installed extension module (scripts/docs_site/griffe_pmlrs.py).
          paths: [python]
          options:
            allow_inspection: false
            extensions:
              - scripts/docs_site/griffe_pmlrs.py
            docstring_style: numpy
            docstring_section_style: table
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_bases: true
            show_if_no_docstring: false
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            merge_init_into_class: true
            # modules in the order of their __all__, classes in source order
            members_order: [__all__, source]
            group_by_category: false
            heading_level: 1
            # Private names out; __call__ (a PmlModel's evaluation) in.
            filters: ["!^_", "^__call__$"]

markdown_extensions:
  - abbr
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight:
      anchor_linenums: true
  - pymdownx.inlinehilite
  - pymdownx.superfences
  # The examples gallery includes the scripts of examples/ (paths from the repository root).
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

validation:
  # A link to a heading that is not there fails the build too (--strict).
  anchors: warn
