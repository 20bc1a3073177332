# The documentation site: `mkdocs build --strict` (tests/test_docs.py runs it); `mkdocs serve`
# to read it while writing.
site_name: tpkern
site_description: Nanometre-accurate diamond-turning tool paths straight from point clouds
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features: [navigation.sections, navigation.top, content.code.copy]
exclude_docs: |
  _hooks.py
hooks:
  - docs/_hooks.py
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            heading_level: 2
            members_order: source
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - From a measurement to a program: walkthrough.md
  - Guide:
      - The command line: commands.md
      - Python: python.md
      - Conventions: conventions.md
      - The zarr layout: zarr-layout.md
      - Production programs: production.md
      - Corrective machining: correction.md
      - Non-smooth surfaces: nonsmooth.md
      - The tool as measured: tool-edge.md
      - Fast tool servo: fts.md
      - Very dense clouds: dense.md
      - The pages of a run: pages.md
  - Writing a plugin: plugins.md
  - Results:
      - Accuracy: accuracy.md
      - Validation report: validation.md
      - The test suite: testing.md
      - Speed: speed.md
  - Reference:
      - Command reference: command-reference.md
      - Python API: api.md
      - Plugin API: plugin-api.md
      - Layout of the code: layout.md
