"""Shared pytest fixtures of the test suite."""
