"""models/ tests: make the shared helpers (models_testlib.py) importable under importlib mode."""

from __future__ import annotations
