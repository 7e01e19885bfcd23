# The documentation site: docs/ as its pages, the API reference from the docstrings.
# Build: `.venv/bin/mkdocs build --strict --site-dir site` (`make docs`). --strict turns every
# warning into a failure: a broken link or anchor, a cross-reference that finds nothing, a
# stale reference or an undocumented public name in the docstrings
# (docs/_griffe/sphinx_roles.py), a numpydoc section griffe cannot parse, a page not in the
# nav. Not with --quiet: mkdocs 1.6 drops the warnings before --strict counts them.
# tests/test_docs.py checks the same without building, then builds it.
site_name: poecal
site_description: Kinematic calibration of serial robot arms with the product-of-exponentials formula
docs_dir: docs
theme:
  name: readthedocs
  navigation_depth: 3
  collapse_navigation: true

extra_css:
  - extra.css

# Not pages: the griffe extensions and their caches.
exclude_docs: |
  _griffe/

nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - Commands: commands.md
  - Method: method.md
  - Formats:
      - Overview: formats.md
      - Measurement CSV: formats/measurements-csv.md
      - Model YAML: formats/model-yaml.md
      - DH table: formats/dh-table.md
      - URDF: formats/urdf.md
      - Cell and collision geometry: formats/cell.md
      - Camera calibration: formats/camera.md
      - Target: formats/target.md
      - Tracker join: formats/tracker-join.md
      - ROS bags: formats/rosbag.md
      - Compensation targets CSV: formats/targets-csv.md
      - Cartesian target lists: formats/cartesian-csv.md
      - Controller exports: formats/exports.md
      - Summary JSON: formats/summary-json.md
  - Robot programs: programs.md
  - Bad input: bad-input.md
  - Architecture: architecture.md
  - Benchmarks: benchmarks.md
  - API reference:
      - Overview: api/index.md
      - poecal: api/poecal.md
      - poecal.io: api/io.md
      - poecal.models: api/models.md
      - poecal.robots: api/robots.md
      - poecal.report: api/report.md
      - poecal.errors: api/errors.md
      - poecal.numbers: api/numbers.md
      - poecal.se3, poecal.so3: api/lie.md

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

markdown_extensions:
  - toc:
      permalink: true
  - admonition
  - tables
  - attr_list

plugins:
  - search
  - autorefs:
      resolve_closest: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            # In this order: #: comments, TypedDict keys, then Sphinx roles (whose
            # public modules are sphinx_roles.PUBLIC: poecal, poecal.io, ...).
            extensions:
              - docs/_griffe/sphinx_roles.py:CommentDocstrings
              - docs/_griffe/sphinx_roles.py:TypedDictKeys
              - docs/_griffe/sphinx_roles.py:SphinxRoles
            docstring_style: numpy
            docstring_section_style: table
            filters: public
            members_order: [__all__, source]
            show_source: false
            show_submodules: false
            show_if_no_docstring: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: false  # the badges need the Material theme's CSS
            show_symbol_type_toc: false
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            merge_init_into_class: true
            heading_level: 2
            line_length: 88
