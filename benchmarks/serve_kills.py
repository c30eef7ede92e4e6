"""Requests lost when ``graspkit serve`` is killed during load (issue 18: 0 over 20 kills).

A loopback server (material model) takes a stream of requests from 4 client threads while this
script kills it with SIGKILL ``--kills`` times and starts it again, as a supervisor would. Each
request goes through :class:`graspkit.client.Client` (retries on connection errors and 503).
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


def serve(port: int) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "graspkit.cli.main", "--quiet", "serve", "--port", str(port),
                             "--models", "material-default"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kills", type=int, default=20)
    ap.add_argument("--requests", type=int, default=400)
    ap.add_argument("--every", type=float, default=1.5, help="seconds between kills (after a restart)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()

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

    proc = serve(port)
    Client(url, retries=100, backoff=0.25).models()
    t0 = time.time()
    kills = 0
    with ThreadPoolExecutor(4) as pool:
        futures = [pool.submit(one, i) for i in range(args.requests)]
        while kills < args.kills and not all(f.done() for f in futures):
            time.sleep(args.every)
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            kills += 1
            proc = serve(port)
        counts = {"answered": 0, "clear error": 0, "lost": 0}
        for f in futures:
            try:
                counts[f.result(timeout=120)] += 1
            except FutureTimeout:
                counts["lost"] += 1
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=30)
    out = {"kills": kills, "requests": args.requests, **counts, "seconds": round(time.time() - t0, 1)}
    print(json.dumps(out, indent=2))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
