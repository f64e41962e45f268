"""DupLog: probabilistic logical interpretation of Duplo assemblies from 3D vision.

A Python port of the DupLog system (van de Leemput, Radboud University, 2013).
The package holds all logic; the console programs in ``tools/`` are thin
front ends.  Importing ``duplog`` is cheap: no numpy, open3d, pyvista or
ProbLog is imported here.
"""

__version__ = "0.1.0"
