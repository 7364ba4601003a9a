"""Render passes: each one job, each declaring the named resources it reads and writes."""
