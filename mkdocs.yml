site_name: fdtools
docs_dir: docs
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
