"""Importers of real recordings into the rim recording format (depth-only unless the input has taps).

* :mod:`rimproc.importers.rosbag` -- ROS 1 / ROS 2 bags of ``sensor_msgs/Image`` depth (rosbags)
* :mod:`rimproc.importers.k4a` -- Azure Kinect Matroska recordings (PyAV)
* :mod:`rimproc.importers.images` -- 16-bit PNG / TIFF sequences (TUM RGB-D convention as an option)
* :mod:`rimproc.importers.npz` -- NumPy taps ``[T,4,H,W]`` or distance ``[T,H,W]``
* :mod:`rimproc.importers.common` -- the checked, streaming depth-only writer they share
"""
