"""importers of rimproc."""
