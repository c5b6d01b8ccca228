"""track of rimproc."""
