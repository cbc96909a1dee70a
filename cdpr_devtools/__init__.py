"""Development support outside the server package: a real server in a subprocess, and a raw
stream client.

:class:`LiveServer` starts ``python -m service.server`` on 127.0.0.1 for the tests, the
benchmarks (bench/), ``cdpr bench --local`` and ``cdpr soak``; :class:`RawStream`
(raw_stream.py) is a websocket client on a plain socket that can pipeline frames or never read
(the fairness test and benchmark). Standard library only; it imports
nothing of the project (the server runs in its own process), so any layer may use it without a
cycle. Named with the project prefix so that it cannot shadow an unrelated installed package.
"""

from cdpr_devtools.live_server import LiveServer, free_port
from cdpr_devtools.raw_stream import RawStream, StreamClosedByServer

__all__ = ["LiveServer", "RawStream", "StreamClosedByServer", "free_port"]
