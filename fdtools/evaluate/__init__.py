"""Evaluation: sample a run's test split through ``fdtools sample``'s code path, score it with
:mod:`fdtools.metrics` under the paper's protocols, write metrics.json / metrics.md / per_sequence.csv
and plots.

* :mod:`.protocol` - Test-A / Test-B member and condition selection, ground truth, controls' inputs
* :mod:`.regions` - the ``default`` and ``reference`` region sets (lip / upper-face indices)
* :mod:`.sampling` - writing prediction stores (``fdtools.sample.sample_to_store``)
* :mod:`.score` - streaming scoring of prediction stores and baselines against the ground truth
* :mod:`.report`, :mod:`.plots` - the report files and PNG figures
* :mod:`.run` - :func:`evaluate_run`, the orchestration behind ``fdtools evaluate``, and
  :func:`evaluate_heads` for every head of a jointly trained run
* :mod:`.lip_error` - the demo's and ``bench_learns``' lip-error check with its controls
"""

__all__ = ["evaluate_heads", "evaluate_lip_error", "evaluate_run", "lip_error_summary"]


def __getattr__(name: str):  # torch and matplotlib load only when evaluation is used
    if name in ("evaluate_heads", "evaluate_run", "lip_error_summary"):
        from fdtools.evaluate import run

        return getattr(run, name)
    if name == "evaluate_lip_error":
        from fdtools.evaluate.lip_error import evaluate_lip_error

        return evaluate_lip_error
    raise AttributeError(name)
