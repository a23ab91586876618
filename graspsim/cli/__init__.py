"""The command-line plumbing of the commands in ``experiments/``: above the batch library
(:mod:`graspsim.batch`), below the commands.

- :mod:`graspsim.cli.parser`: :class:`~graspsim.cli.parser.OneLineParser` (one error line, exit
  code 2) and the argument types;
- :mod:`graspsim.cli.config_flags`: the trial configuration from the command line (``--set``,
  ``--config``, the commands' own configuration flags, their precedence), over
  :mod:`graspsim.batch.settings`;
- :mod:`graspsim.cli.flags`: the flags the commands share (``--law``, ``--workers``,
  ``--executor``, ``--curvature``, ..., a one-trial command's);
- :mod:`graspsim.cli.batch_command`: a batch command's flags, the run and its terminal report;
- :mod:`graspsim.cli.one_trial`: a one-trial command's output checks and report lines.
"""
