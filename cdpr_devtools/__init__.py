"""Development support outside the server package: a real server in a subprocess.

:class:`LiveServer` starts ``python -m service.server`` on 127.0.0.1 for the tests, the
benchmarks (bench/), ``cdpr bench --local`` and ``cdpr soak``. Standard library only; it imports
nothing of the project (the server runs in its own process), so any layer may use it without a
cycle. Named with the project prefix so that it cannot shadow an unrelated installed package.
"""

from cdpr_devtools.live_server import LiveServer, free_port

__all__ = ["LiveServer", "free_port"]
