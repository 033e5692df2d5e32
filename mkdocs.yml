site_name: crowdtrack
site_description: Track and count people in drone video (Ptak & Kraft, 2025), with the paper's evaluation
repo_name: crowdtrack
docs_dir: docs
site_dir: build/site
strict: true
exclude_docs: |
  *.py
  hooks/
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Annotating your footage: annotate.md
  - Live monitoring: live.md
  - Many videos on Ray: batch.md
  - How it works: how-it-works.md
  - Formats: formats.md
  - Bad input and interrupted runs: robustness.md
  - Evaluation protocol: evaluation.md
  - Benchmarks and results: benchmarks.md
  - Tracker design notes: tracker-notes.md
  - Reference:
      - Command line: cli.md
      - Python API:
          - Overview: api/index.md
          - Jobs: api/jobs.md
          - Tracking: api/tracking.md
          - Localiser: api/localiser.md
          - Metrics: api/metrics.md
          - Geometry and report: api/geo.md
          - Files and errors: api/io.md
          - Simulation: api/sim.md
  - Architecture: architecture.md
  - Changelog: changelog.md

hooks:
  - docs/hooks/cli_reference.py

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/hooks/griffe_markdown.py:MarkdownDocstrings
            docstring_style: google
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            show_symbol_type_heading: true
            members_order: source
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: true
            heading_level: 3
            filters: ["!^_"]
