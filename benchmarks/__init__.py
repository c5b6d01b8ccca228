"""Performance benchmarks, each printing one JSON object; run from the repository root as ``python -m benchmarks.<name>``."""
