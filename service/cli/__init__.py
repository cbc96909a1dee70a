"""``cdpr`` command line: run the service, or talk to one.

Modules: commands (the parser and the service commands), model (``cdpr model``, ``cdpr
payload``), design (``cdpr design``), solve (``cdpr solve``), tokens (``cdpr tokens``), sag
(``cdpr sag``).
"""

from __future__ import annotations

from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``cdpr`` command (kept here so ``service.cli:main`` stays a valid entry point)."""
    from service.cli.commands import main as run  # noqa: PLC0415 - the parser imports every command

    return run(argv)
