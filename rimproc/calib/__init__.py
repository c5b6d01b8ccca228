"""calib of rimproc."""
