"""graspsim: the paper's grasp controllers on a simulated WAM arm and BarrettHand.

Importing graspsim first pins OpenBLAS's kernels (:mod:`graspsim.blas_kernels`), so that the same
seed gives the same record on more machines (docs/design.md, Determinism).
"""

from graspsim.blas_kernels import pin_openblas_kernels

pin_openblas_kernels()
