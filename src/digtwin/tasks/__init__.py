"""End-to-end jobs built on the public API (numerical core: no I/O)."""

from .dig import DigResult, SEED_RESULTS, default_dig_task, run_dig

__all__ = ["run_dig", "DigResult", "default_dig_task", "SEED_RESULTS"]
