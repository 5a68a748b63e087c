# The documentation site: `python -m mkdocs build --strict` (scripts/test.sh) writes it into
# site/; `python -m mkdocs serve` shows it while editing. Needs sloshy built or installed (the
# API reference reads the compiled module's docstrings) and `pip install '.[docs]'`.
site_name: sloshy
site_description: Fast 2D SPH fluid simulation from Python, on a Rust core
docs_dir: docs
theme:
  name: material
  font: false  # the system's fonts: nothing is fetched from outside at build or view time
  features:
    - content.code.copy
    - navigation.sections
    - navigation.top
nav:
  - Home: index.md
  - User guide:
      - Using sloshy from Python: user-guide.md
      - Command line and output: command-line.md
      - Scene files: scene-files.md
      - Parameters: parameters.md
  - Examples: examples.md
  - Solvers and accuracy:
      - Solvers: solvers.md
      - Speed and accuracy: speed-accuracy.md
      - Full trade tables: tradeoff/table.md
      - Validation: validation.md
  - Performance:
      - Performance: performance.md
      - Criterion run of 2026-12-12: bench/criterion_20261212.md
  - Architecture: architecture.md
  - Python API: api.md
exclude_docs: |
  /_ext/
# every link, anchor and page checked (--strict turns these warnings into errors)
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:  # --8<-- "examples/x.py" includes a file; a missing one is an error
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [python]
          options:
            extensions:
              - docs/_ext/runtime_docstrings.py:RuntimeDocstrings
            # griffe reads sloshy._core from its stub, never by importing it, so a source tree
            # (with the compiled module in it) and an installed sloshy give the same pages
            allow_inspection: false
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
