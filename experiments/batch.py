"""Not a command: ``python -m experiments.batch`` (once an alias of ``experiments.regression
--regenerate``) names the commands that run batches. The batch library is :mod:`graspsim.batch`
(a run: :func:`graspsim.batch.runs.run_batch`)."""

from __future__ import annotations

import sys

#: What ``python -m experiments.batch`` says.
NOT_A_COMMAND = (
    "error: experiments.batch is not a command (the batch library is graspsim.batch): run "
    "experiments with "
    "python -m experiments.towel_roll, experiments.bottles or experiments.compare, and "
    "regenerate the regression references with python -m experiments.regression --regenerate"
)


if __name__ == "__main__":
    print(NOT_A_COMMAND, file=sys.stderr)
    sys.exit(2)
