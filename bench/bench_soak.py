"""Soak test of the service against a real uvicorn on 127.0.0.1 (one command).

    .venv/bin/python bench/bench_soak.py               # 10 minutes
    .venv/bin/python bench/bench_soak.py --minutes 30  # the closing-note run

8 REST clients (reads, /distribute, small synchronous maps, robot writes with If-Match, deletes
and re-creates, 5 % invalid requests), 4 control streams at 500 Hz (cdpr_client, msgpack, the
dedicated stream plane), workspace jobs back to back with cancels and deletes, a SIGKILL of the
stream plane at 40 % and of a job worker at 60 % of the run (cdpr_devtools/soak.py). Prints the
server
RSS after warm-up, at the end and at its maximum (goal: growth ≤ 10 % after warm-up), the 5xx
count (goal 0), acknowledged writes lost on re-read (goal 0), stream replies later than 2 ms,
jobs completed / cancelled / failed and the database size.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cdpr_devtools.soak import run_soak  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="run length (default 10)")
    ap.add_argument("--rest-clients", type=int, default=8)
    ap.add_argument("--streams", type=int, default=4)
    ap.add_argument("--rate", type=float, default=500.0, help="stream rate [Hz]")
    ap.add_argument("--no-chaos", action="store_true", help="no SIGKILLs")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    report = run_soak(
        args.minutes * 60.0,
        rest_clients=args.rest_clients,
        streams=args.streams,
        rate_hz=args.rate,
        chaos=not args.no_chaos,
        seed=args.seed,
        progress=True,
    )
    print("\n".join(report.lines()))
    ok = (
        report.count_5xx == 0
        and not report.writes_lost
        and report.etag_reuse == 0
        and report.rss_growth <= 0.10
    )
    print("goals (0 5xx, 0 lost writes, RSS growth <= 10 %):", "met" if ok else "NOT met")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
