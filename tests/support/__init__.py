"""Fixtures shared by the tests and the benchmarks: synthetic recordings, networks and sensors.

The library (rimproc, simbench) never imports this package.
"""
