"""The commands users run (python -m experiments.NAME --help)."""

import graspsim  # noqa: F401  (first: pins the BLAS kernels before numpy loads)
