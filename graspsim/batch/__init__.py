"""The batch library: an experiment's trials run, recorded, summarised and checked. The commands
of ``experiments/`` are thin layers over it. Read top-down, following one batch:

- :mod:`graspsim.batch.experiment`: :class:`~graspsim.batch.experiment.Experiment` (a name, a
  trial configuration, how many trials, a base seed), the seed of each trial, a run's default
  name;
- :mod:`graspsim.batch.runs`: :func:`~graspsim.batch.runs.run_batch`, the run itself: the
  output folder, its ``run.json`` and ``--resume``, the trials handed to a runner, the derived
  files (summary, timing, figures, contact sheet);
- :mod:`graspsim.batch.pool` and :mod:`graspsim.batch.ray_executor`: the runners, side by side
  behind one :class:`~graspsim.batch.pool.TrialRunner` protocol (a process pool on this
  machine; Ray tasks on a cluster);
- :mod:`graspsim.batch.records`: one trial into a JSON-ready record (:func:`run_one`, faults
  included), the append-only, locked ``trials.jsonl`` and its reader;
- :mod:`graspsim.batch.summary`: the deterministic ``summary.json`` and the mean residuals;
- :mod:`graspsim.batch.figures`: ``orientation.png`` and ``residuals.png``;
- :mod:`graspsim.batch.references` and :mod:`graspsim.batch.regression_checks`: the regression
  references, the reduced runs and their statistics.
"""
