"""score of rimproc."""
