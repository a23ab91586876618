"""The batch library: an experiment's trials run, recorded, summarised and checked. The commands
of ``experiments/`` are thin layers over it (their command-line plumbing is :mod:`graspsim.cli`).
Read top-down, following one batch:

- :mod:`graspsim.batch.experiment`: :class:`~graspsim.batch.experiment.Experiment` (a name, a
  trial configuration, how many trials, a base seed), the seed of each trial, a run's default
  name;
- :mod:`graspsim.batch.runs`: :func:`~graspsim.batch.runs.run_batch`, the run itself: the
  output folder, its ``run.json`` and ``--resume``, the trials handed to a runner, the derived
  files (summary, timing, figures, contact sheet);
- :mod:`graspsim.batch.pool` and :mod:`graspsim.batch.ray_executor`: the runners, side by side
  behind one :class:`~graspsim.batch.pool.TrialRunner` protocol (a process pool on this
  machine; Ray tasks on a cluster);
- :mod:`graspsim.batch.records`: one trial into a JSON-ready record (``run_one``, faults
  included), the append-only, locked ``trials.jsonl`` and its reader;
- :mod:`graspsim.batch.summary`: the deterministic ``summary.json`` and the mean residuals;
- :mod:`graspsim.batch.figures`: ``orientation.png`` and ``residuals.png``.

Over runs:

- :mod:`graspsim.batch.settings`: TrialConfig's fields from text, TOML or JSON (``--set``,
  ``--config``, a run's ``run.json``);
- :mod:`graspsim.batch.results`: runs as pandas DataFrames, their export;
- :mod:`graspsim.batch.reproduce`: a batch trial run again and compared with its record;
- :mod:`graspsim.batch.comparison`: the control laws side by side on the paper's experiments;
- :mod:`graspsim.batch.sweep`: the robustness sweep, one factor at a time;
- :mod:`graspsim.batch.references`, :mod:`graspsim.batch.regression_checks` and
  :mod:`graspsim.batch.planted`: the regression references, the reduced runs, their statistics
  and report, and the planted regressions it must catch.
"""
