"""DupLog: probabilistic logical interpretation of Duplo assemblies from 3D vision.

A Python port of the DupLog system (van de Leemput, Radboud University, 2013).
The package holds all logic; the console programs in ``tools/`` are thin
front ends.  Importing ``duplog`` is cheap: no numpy, open3d, pyvista or
ProbLog is imported here.
"""

import os as _os

# DupLog's arrays are (n, 3) point sets: products with 3x3 matrices are memory
# bound, and OpenBLAS's spinning worker threads nearly double their CPU time
# (measured in the simulator).  One BLAS thread per process, unless the user
# says otherwise; set before any tool imports numpy.
_os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

__version__ = "0.1.0"
