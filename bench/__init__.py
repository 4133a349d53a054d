"""Benchmarks: `python -m bench` runs every area; `python -m bench.<area>` one."""
