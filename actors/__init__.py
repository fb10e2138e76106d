"""Thin Ray actor shells around the plain classes of `cmctd` and `runtime`."""
