"""One function per processing stage, with typed inputs and outputs (re-exported by :mod:`rimproc`).

Each stage takes recordings as paths or open :class:`~rimproc.io.Recording`
objects and calibrations as paths or :class:`~rimproc.calibration.Calibration`
objects, and returns a typed result; the command line, ``rimproc batch`` and
the bench all call these functions.
"""
