"""Scores against ground truth: the only part of rimproc that reads ``/truth``."""
