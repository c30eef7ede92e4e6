"""Scripted labelling against a real ``graspkit label serve`` that is killed with -9 at random moments
and started again; afterwards every label the server acknowledged must be in the database.

Used by tests/label/test_label_crash.py (a few kills) and benchmarks/label_bench.py (100 kills).
"""

from __future__ import annotations

import random
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from conftest import Server


@dataclass
class CrashReport:
    kills: int = 0
    acknowledged: int = 0      # labels the server answered 200 for (committed, by its promise)
    lost: list[int] = field(default_factory=list)  # acknowledged events missing or changed after the kills
    in_flight: int = 0         # posts cut off by a kill (no answer): allowed to be lost or kept
    in_flight_kept: int = 0    # ... of which the database holds the label anyway


def crash_loop(data: Path, db: Path, kills: int, seed: int = 0, max_wait_s: float = 0.6) -> CrashReport:
    """Label as fast as HTTP allows while the server is killed ``kills`` times (after a random 0 to
    ``max_wait_s`` s of labelling each time)."""
    import sqlite3

    import httpx

    rng = random.Random(seed)
    server = Server(data, db, "--model", "none", "--annotator", "crash")
    report = CrashReport()
    acked: dict[int, str] = {}  # event id -> the unique mode it carried
    cut: list[str] = []
    counter = 0
    try:
        for _ in range(kills):
            server.start()
            items = list(range(1, httpx.get(server.url + "/api/progress").json()["total"] + 1))  # ids 1..N
            stop = threading.Event()

            def label() -> None:
                nonlocal counter
                with httpx.Client(base_url=server.url, timeout=5) as c:
                    while not stop.is_set():
                        counter += 1
                        mode = f"m{counter}"
                        item = items[counter % len(items)]
                        try:
                            r = c.post(f"/api/items/{item}", json={"action": "label",
                                                                   "value": {"label": "failure", "mode": mode}})
                        except httpx.HTTPError:
                            cut.append(mode)
                            return
                        if r.status_code == 200:
                            acked[r.json()["saved"]] = mode

            t = threading.Thread(target=label)
            t.start()
            time.sleep(rng.uniform(0.0, max_wait_s))
            server.kill9()
            stop.set()
            t.join(timeout=30)
            report.kills += 1
    finally:
        server.stop()
    db_conn = sqlite3.connect(db)
    try:
        rows = {r[0]: r[1] for r in db_conn.execute("SELECT id, value FROM events WHERE action = 'label'")}
    finally:
        db_conn.close()
    import json

    modes = {json.loads(v)["mode"] for v in rows.values()}
    report.acknowledged = len(acked)
    report.lost = sorted(e for e, m in acked.items() if e not in rows or json.loads(rows[e])["mode"] != m)
    report.in_flight = len(cut)
    report.in_flight_kept = sum(m in modes for m in cut)
    return report

