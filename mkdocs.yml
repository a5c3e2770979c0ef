site_name: fdtools
site_description: Speech-driven 3D facial animation toolkit (FaceDiffuser), one zarr store for every facial dataset
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          # read from the source tree, never imported: building the site needs neither torch nor a store
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
# a link to a page that does not exist fails the strict build; repository files outside docs/ are named
# in code spans, not linked
validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Command line: commands.md
  - Splits: splits.md
  - Training: training.md
  - Sampling: sampling.md
  - Evaluation: evaluation.md
  - Render and view: render-and-view.md
  - Retarget and export: retarget-and-export.md
  - Python API: python-api.md
  - The store: store.md
  - Installing: installing.md
  - Fidelity: fidelity.md
  - Architecture: architecture.md
  - Tests and benchmarks: tests-and-benchmarks.md
  - Benchmarks: benchmarks.md
  - API reference:
      - Entry points: api/index.md
      - Store: api/store.md
      - Records and readers: api/records.md
      - Pipelines: api/pipeline.md
      - Sampling: api/sample.md
      - Metrics: api/metrics.md
      - Evaluation: api/evaluate.md
      - Retarget: api/retarget.md
      - Export: api/export.md
