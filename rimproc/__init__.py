"""rimproc: batch processing of time-of-flight range-imaging recordings.

The public face is small and cheap to import (no open3d, pybullet, GTSAM or
Dask at import time):

* :mod:`rimproc.io` -- HDF5 recordings (:func:`open_recording`, :class:`RecordingWriter`)
* :mod:`rimproc.decode` -- four taps to phase, amplitude, offset, distance
* :mod:`rimproc.camera` -- rays, projection, undistortion, z-depth <-> radial distance
* :mod:`rimproc.model` -- parameter dataclasses (intrinsics, distortion, sensor info)
* :mod:`rimproc.errors` -- :class:`InputError` (bad input, exit code 2)
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
