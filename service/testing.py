"""Deprecated location of :class:`~cdpr_devtools.live_server.LiveServer` (issue 15.5).

The live-server support moved out of the server package to :mod:`cdpr_devtools`; import it from
there. This re-export remains only until bench/bench_service.py has switched, then goes.
"""

from cdpr_devtools.live_server import LiveServer, free_port

__all__ = ["LiveServer", "free_port"]
