"""simbench: time-of-flight scene simulator and test bench for rimproc."""

__version__ = "0.1.0"
