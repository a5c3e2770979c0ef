"""The embedded default job, ``fdtools demo`` (what ``make demo`` runs on a fresh machine).

* :mod:`fdtools.demo.run`: the steps in order (synth, ingest, split, validate, previews, train, sample,
  retarget and export) and :func:`run_demo`;
* :mod:`fdtools.demo.train`: train a demo pipeline briefly and score it against the baselines;
* :mod:`fdtools.demo.sample`: sample the held-out test audio and the shared real speech;
* :mod:`fdtools.demo.export`: retarget the rig predictions to the demo's custom rig and export them.
"""

from fdtools.demo.run import DEMO_PIPELINES, JOINT_PIPELINE, prepare_dataset, run_demo

__all__ = ["DEMO_PIPELINES", "JOINT_PIPELINE", "prepare_dataset", "run_demo"]
