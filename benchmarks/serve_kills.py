"""Requests lost when ``graspkit serve`` is killed during load (issue 18: 0 over 20 kills).

A loopback server (material model, ``graspkit serve --workers 2``) takes a stream of requests from
4 client threads while this script kills one of its worker processes (a random live one, whether
or not the other is up) with SIGKILL every ``--every`` seconds, ``--kills`` times; graspkit's
supervisor (uvicorn's, behind ``--workers``) starts a new worker each time. ``--workers 1
--restart-here`` instead kills the whole server and starts it again from this script, as an outside
supervisor (systemd) would. Each request goes through :class:`graspkit.client.Client` (retries on
connection errors and 503).
Counted: answered, clear errors, and lost (no answer and no error within the time cap). Bounded:
``--requests`` requests, each retried for at most ~60 s; loopback only.

    .venv/bin/python benchmarks/serve_kills.py --kills 20 --json runs/serve_kills.json
"""

from __future__ import annotations

import argparse
import json
import signal
import socket
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor, TimeoutError as FutureTimeout
from pathlib import Path

import cv2
import numpy as np


def serve(port: int, workers: int) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "graspkit.cli.main", "--quiet", "serve", "--port", str(port),
                             "--models", "material-default", "--workers", str(workers)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def children(pid: int) -> list[int]:
    """The server's worker processes: live children of ``pid`` started by multiprocessing's spawn
    (Linux /proc; a resource tracker or other helper is not a worker)."""
    from serve_load import child_pids  # this folder is on the path when a script here runs

    out = []
    for c in child_pids(pid):
        try:
            if b"spawn_main" in Path(f"/proc/{c}/cmdline").read_bytes():
                out.append(c)
        except OSError:
            pass
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kills", type=int, default=20)
    ap.add_argument("--requests", type=int, default=400)
    ap.add_argument("--every", type=float, default=1.5, help="seconds between kills (after a restart)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--restart-here", action="store_true", help="kill the whole server and restart it from here")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    if args.workers < 2 and not args.restart_here:
        ap.error("one worker has no supervisor inside graspkit: use --workers 2 or --restart-here")

    import httpx

    from graspkit.client import Client, ServiceError

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    tmp = Path(tempfile.mkdtemp(prefix="graspkit-kills-"))
    cv2.imwrite(str(tmp / "p.png"), np.random.default_rng(0).integers(0, 255, (80, 80, 3), dtype=np.uint8))
    url = f"http://127.0.0.1:{port}"

    def one(_: int) -> str:
        with Client(url, retries=300, backoff=0.2, timeout=5) as c:
            try:
                c.material(tmp / "p.png")
                return "answered"
            except ServiceError:
                return "clear error"
            except httpx.HTTPError:
                return "clear error"

    import os
    import random

    rng = random.Random(0)
    proc = serve(port, args.workers)
    Client(url, retries=400, backoff=0.25).models()
    t0 = time.time()
    kills, victims = 0, []
    with ThreadPoolExecutor(4) as pool:
        futures = [pool.submit(one, i) for i in range(args.requests)]
        while kills < args.kills and not all(f.done() for f in futures):
            time.sleep(args.every)
            if args.restart_here:
                proc.send_signal(signal.SIGKILL)
                proc.wait()
                proc = serve(port, args.workers)
            else:
                live = children(proc.pid)
                if not live:
                    continue  # the supervisor is between workers: nothing to kill this round
                victim = rng.choice(live)
                os.kill(victim, signal.SIGKILL)
                victims.append(victim)
            kills += 1
        counts = {"answered": 0, "clear error": 0, "lost": 0}
        for f in futures:
            try:
                counts[f.result(timeout=120)] += 1
            except FutureTimeout:
                counts["lost"] += 1
    if not args.restart_here:  # let the supervisor bring the pool back before counting it
        deadline = time.time() + 120
        while time.time() < deadline and len(children(proc.pid)) < args.workers:
            time.sleep(1)
    alive = len(children(proc.pid))
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=60)
    out = {"kills": kills, "workers": args.workers, "restart": "here" if args.restart_here else "graspkit supervisor",
           "requests": args.requests, **counts, "seconds": round(time.time() - t0, 1),
           "workers_alive_at_end": alive if not args.restart_here else None}
    print(json.dumps(out, indent=2))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
