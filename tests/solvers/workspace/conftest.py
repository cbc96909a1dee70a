"""Workspace tests: make workspace_testlib.py importable under importlib mode."""

from __future__ import annotations
