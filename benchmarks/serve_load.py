"""Load test of ``graspkit serve`` (issue 18, item 6 and its Figures), on loopback only.

What it does, every loop bounded in request count *and* wall-clock time (it stops by itself):

1. renders 640x480 RGB-D tabletop scenes (the simulator renders square images, ``SceneConfig.size``:
   a 640x640 render is cropped to its middle 480 rows, so no pixel is interpolated) written as an
   RGB PNG and a 16-bit depth PNG in mm (``--depth-format tiff``: float TIFF in metres), and
   container-scan pairs (``simulate_sequence`` + ``write_scan_file``) plus one state table;
2. measures the in-process predictors on the same files (``graspkit.load(..., device="cpu",
   backend=...)``, the server's backend: ``auto`` = onnxruntime on the CPU),
   ``predict_files`` for grasp, ``read_scan_file`` x 2 + ``predict_pairs`` per pair for verify), in
   this process, before the server is started (so the two never share the cores);
3. starts ``python -m graspkit.cli.main serve`` on a free 127.0.0.1 port with the grasp and verify
   models (``--max-batch``, ``--max-wait-ms``, ``--queue``, ``--timeout`` passed through) and waits
   for ``/readyz``;
4. closed loop (asyncio + ``httpx.AsyncClient``, N workers each sending back to back) for
   ``/v1/grasp`` and ``/v1/verify`` at concurrency 1, 2, 4, 8, 16, 32: at most
   ``min(--per-worker * N, --cap)`` requests and ``--level-s`` seconds per level (less when the
   whole sweep's ``--budget-s`` runs short); throughput, p50 / p99 latency, answers by status,
   mean micro-batch size (from ``/metrics``), server and client CPU use;
5. open loop at a fixed ``--rate`` (10 req/s) for ``--open-s`` (10 s) on ``/v1/grasp``; latency
   counted from each request's scheduled send time (no coordinated omission);
6. ``/v1/verify`` with a state table (many pairs per request), a short closed loop, for pairs/s;
7. stops the server with SIGTERM (SIGKILL after 30 s, recorded), prints a Rich table, writes
   ``--json FILE`` with every figure, the settings and the machine (cpu count, load average,
   CPU steal, versions, date).

Note: the load generator runs on the same 2 cores as the server, so the figures are for
client + server sharing the machine (the client's CPU seconds are recorded per level).

Run:  PYTHONPATH=src .venv/bin/python benchmarks/serve_load.py --json runs/serve_load.json
      PYTHONPATH=src .venv/bin/python benchmarks/serve_load.py --quick        # ~1 min smoke run
"""

from __future__ import annotations

import argparse
import asyncio
import datetime as _dt
import json
import os
import platform
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any, Awaitable, Callable

import numpy as np

HOST = "127.0.0.1"  # loopback only, never configurable
REPO = Path(__file__).resolve().parents[1]
TARGETS = {"grasp_p99_ms_at_10rps": 60.0, "grasp_peak_share_of_inprocess": 0.80, "verify_pairs_per_s": 200.0}


# --- small helpers --------------------------------------------------------------------------------

def pct(values: list[float], q: float) -> float | None:
    return float(np.percentile(np.asarray(values), q)) if values else None


def ms(x: float | None) -> float | None:
    return None if x is None else round(x * 1e3, 2)


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


def loadavg() -> list[float]:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return []


def cpu_steal_ticks() -> int | None:
    try:
        fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()
        return int(fields[8])
    except (OSError, IndexError, ValueError):
        return None


def proc_cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of process ``pid`` and its live children (the workers of
    ``--workers N``; Linux /proc), None elsewhere."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        fields = stat[stat.rindex(")") + 2:].split()
        own = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None
    return own + sum(proc_cpu_s(c) or 0.0 for c in child_pids(pid))


def child_pids(pid: int) -> list[int]:
    """The live child processes of ``pid`` (Linux /proc; none elsewhere)."""
    try:
        return [int(c) for t in Path(f"/proc/{pid}/task").iterdir() for c in (t / "children").read_text().split()]
    except (OSError, ValueError):
        return []


def self_cpu_s() -> float:
    t = os.times()
    return t.user + t.system


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def git_commit() -> str | None:
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True, timeout=5)
        dirty = subprocess.run(["git", "status", "--porcelain"], cwd=REPO, capture_output=True, text=True, timeout=5)
        return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "") if head.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def versions() -> dict[str, str | None]:
    out: dict[str, str | None] = {"python": platform.python_version()}
    for mod in ("graspkit", "torch", "httpx", "fastapi", "uvicorn", "numpy", "cv2"):
        try:
            m = __import__(mod)
            out[mod] = getattr(m, "__version__", None)
        except Exception:  # noqa: BLE001 - a version is informative only
            out[mod] = None
    return out


# --- inputs -----------------------------------------------------------------------------------------

def make_inputs(work: Path, n_scenes: int, n_sequences: int, depth_format: str, table_states: int) -> dict[str, Any]:
    """640x480 RGB-D files, scan pairs and one state table under ``work``; bytes kept in memory."""
    import cv2

    from graspkit.io.container_scans import write_scan_file, write_state_table
    from graspkit.sim.container import SimConfig, simulate_sequence
    from graspkit.sim.tabletop import SceneConfig, render_scene

    work.mkdir(parents=True, exist_ok=True)
    images = []
    for i in range(n_scenes):
        view = render_scene(i, 0, SceneConfig(size=640))
        top = (view.rgb.shape[0] - 480) // 2
        rgb, depth = view.rgb[top:top + 480], view.stereo_depth[top:top + 480]
        depth = np.where(np.isfinite(depth), depth, 0).astype(np.float32)
        assert rgb.shape[:2] == (480, 640) and depth.shape == (480, 640)
        rp = work / f"rgb_{i}.png"
        cv2.imwrite(str(rp), np.ascontiguousarray(rgb[:, :, ::-1]))
        if depth_format == "png":
            dp = work / f"depth_{i}.png"
            cv2.imwrite(str(dp), np.clip(np.round(depth * 1000), 0, 65535).astype(np.uint16))
        else:
            dp = work / f"depth_{i}.tiff"
            cv2.imwrite(str(dp), depth)
        images.append({"rgb": rp, "depth": dp, "rgb_bytes": rp.read_bytes(), "depth_bytes": dp.read_bytes(),
                       "object": view.object_id, "valid_depth": round(float((depth > 0).mean()), 3)})
    pairs = []
    for s in range(n_sequences):
        scans, _ = simulate_sequence(s, 7, SimConfig(picks=(3, 3)))
        for k in range(len(scans) - 1):
            b, a = work / f"seq{s}_{k}_before.scan", work / f"seq{s}_{k}_after.scan"
            write_scan_file(b, scans[k])
            write_scan_file(a, scans[k + 1])
            bn, an = work / f"seq{s}_{k}_before.npz", work / f"seq{s}_{k}_after.npz"  # the binary twins
            write_scan_file(bn, scans[k])
            write_scan_file(an, scans[k + 1])
            pairs.append({"before": b, "after": a, "before_bytes": b.read_bytes(), "after_bytes": a.read_bytes(),
                          "before_npz": bn.read_bytes(), "after_npz": an.read_bytes()})
    scans, _ = simulate_sequence(100, 7, SimConfig(picks=(table_states - 1, table_states - 1)))
    tp = write_state_table(work / "states.tsv", scans)
    table = {"path": Path(tp), "bytes": Path(tp).read_bytes(), "pairs": len(scans) - 1}
    return {"images": images, "pairs": pairs, "table": table}


# --- in-process figures -------------------------------------------------------------------------------

def inprocess(inputs: dict[str, Any], wall_s: float, n_max: int, top_k: int, backend: str) -> dict[str, Any]:
    import torch

    import graspkit
    from graspkit.grasp.predict import predict_files
    from graspkit.io.container_scans import iter_table_pairs, read_scan_file, read_state_table

    out: dict[str, Any] = {"torch_threads": torch.get_num_threads(), "backend": backend}
    g = graspkit.load("grasp-default", device="cpu", backend=backend)
    g.warmup()
    imgs = inputs["images"]
    for im in imgs[:2]:
        predict_files(g, im["rgb"], im["depth"], top_k=top_k)
    lat, fwd = [], []
    t0 = time.perf_counter()
    while len(lat) < n_max and time.perf_counter() - t0 < wall_s:
        im = imgs[len(lat) % len(imgs)]
        t = time.perf_counter()
        r = predict_files(g, im["rgb"], im["depth"], top_k=top_k)
        lat.append(time.perf_counter() - t)
        fwd.append(r["ms"] / 1e3)
    el = time.perf_counter() - t0
    out["grasp"] = {"n": len(lat), "seconds": round(el, 2), "per_s": round(len(lat) / el, 2),
                    "p50_ms": ms(pct(lat, 50)), "p99_ms": ms(pct(lat, 99)),
                    "predict_p50_ms": ms(pct(fwd, 50)), "what": "predict_files(rgb.png, depth) per image, top_k"}

    v = graspkit.load("verify-default", device="cpu", backend=backend)
    v.warmup()
    pairs = inputs["pairs"]
    v.predict_pairs([(read_scan_file(pairs[0]["before"]), read_scan_file(pairs[0]["after"]))])
    lat, rd, nn = [], [], []
    t0 = time.perf_counter()
    while len(lat) < n_max and time.perf_counter() - t0 < wall_s:
        p = pairs[len(lat) % len(pairs)]
        t = time.perf_counter()
        b, a = read_scan_file(p["before"]), read_scan_file(p["after"])
        t1 = time.perf_counter()
        v.predict_pairs([(b, a)])
        t2 = time.perf_counter()
        lat.append(t2 - t)
        rd.append(t1 - t)
        nn.append(t2 - t1)
    el = time.perf_counter() - t0
    out["verify"] = {"n": len(lat), "seconds": round(el, 2), "pairs_per_s": round(len(lat) / el, 2),
                     "p50_ms": ms(pct(lat, 50)), "p99_ms": ms(pct(lat, 99)),
                     "read_two_scans_p50_ms": ms(pct(rd, 50)), "predict_pairs_p50_ms": ms(pct(nn, 50)),
                     "what": "read_scan_file x2 + predict_pairs([pair]) per pair"}

    from graspkit.io.container_scans import parse_scan_npz

    n, t0 = 0, time.perf_counter()
    while n < n_max and time.perf_counter() - t0 < wall_s / 2:
        p = pairs[n % len(pairs)]
        v.predict_pairs([(parse_scan_npz(p["before_npz"]), parse_scan_npz(p["after_npz"]))])
        n += 1
    el = time.perf_counter() - t0
    out["verify_npz"] = {"n": n, "seconds": round(el, 2), "pairs_per_s": round(n / el, 2),
                         "what": "parse_scan_npz x2 + predict_pairs([pair]) per pair"}

    tab = inputs["table"]
    n, t0 = 0, time.perf_counter()
    while n < max(3, n_max // 10) and time.perf_counter() - t0 < wall_s / 2:
        got = list(iter_table_pairs(read_state_table(tab["path"])))
        v.predict_pairs(got)
        n += 1
    el = time.perf_counter() - t0
    out["verify_table"] = {"n_tables": n, "pairs_per_table": tab["pairs"], "seconds": round(el, 2),
                           "pairs_per_s": round(n * tab["pairs"] / el, 2),
                           "what": "read_state_table + predict_pairs(all pairs) per table"}
    return out


# --- the server -------------------------------------------------------------------------------------

def start_server(args, port: int, log_path: Path) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "graspkit.cli.main", "serve", "--host", HOST, "--port", str(port),
           "--models", "grasp-default,verify-default", "--device", "cpu",
           "--max-batch", str(args.max_batch), "--max-wait-ms", str(args.max_wait_ms),
           "--queue", str(args.queue), "--timeout", str(args.timeout), "--workers", str(args.workers),
           "--backend", args.backend]
    env = dict(os.environ)
    src = str(REPO / "src")
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")

    def die_with_parent() -> None:  # Linux: the server gets SIGTERM if this script is killed
        try:
            import ctypes

            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
        except Exception:  # noqa: BLE001
            pass

    log = open(log_path, "w")
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env, cwd=REPO,
                            preexec_fn=die_with_parent if sys.platform.startswith("linux") else None)
    proc.cmd = cmd  # type: ignore[attr-defined]
    log.close()
    return proc


def wait_ready(proc: subprocess.Popen, base: str, timeout_s: float, log_path: Path) -> float:
    import httpx

    t0 = time.perf_counter()
    with httpx.Client(base_url=base, timeout=2.0, trust_env=False) as c:
        while time.perf_counter() - t0 < timeout_s:
            if proc.poll() is not None:
                raise RuntimeError(f"graspkit serve exited ({proc.returncode}) before ready:\n"
                                   + log_path.read_text()[-3000:])
            try:
                r = c.get("/readyz")
                if r.status_code == 200 and r.json().get("ready"):
                    return time.perf_counter() - t0
            except httpx.HTTPError:
                pass
            time.sleep(0.25)
    raise RuntimeError(f"graspkit serve not ready within {timeout_s} s:\n" + log_path.read_text()[-3000:])


def stop_server(proc: subprocess.Popen, wait_s: float = 30.0) -> dict[str, Any]:
    if proc.poll() is not None:
        return {"already_exited": True, "returncode": proc.returncode, "killed": False}
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGTERM)
    killed = False
    try:
        proc.wait(timeout=wait_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=10)
        killed = True
    return {"signal": "SIGTERM", "returncode": proc.returncode, "seconds_to_exit": round(time.perf_counter() - t0, 2),
            "killed": killed, "exited": proc.poll() is not None}


_BATCH = re.compile(r'^graspkit_batch_size_(sum|count)\{model="(\w+)"\}\s+([0-9.eE+-]+)', re.M)


async def batch_stats(client) -> dict[str, tuple[float, float]]:
    try:
        text = (await client.get("/metrics")).text
    except Exception:  # noqa: BLE001 - informative only
        return {}
    got: dict[str, dict[str, float]] = {}
    for kind, model, value in _BATCH.findall(text):
        got.setdefault(model, {})[kind] = float(value)
    return {m: (d.get("sum", 0.0), d.get("count", 0.0)) for m, d in got.items()}


# --- load loops ---------------------------------------------------------------------------------------

def senders(inputs: dict[str, Any], top_k: int) -> dict[str, Callable[[Any], Awaitable[Any]]]:
    imgs, pairs, table = inputs["images"], inputs["pairs"], inputs["table"]
    depth_type = "image/png" if imgs[0]["depth"].suffix == ".png" else "image/tiff"
    count = Counter()

    async def grasp(client):
        im = imgs[count["grasp"] % len(imgs)]
        count["grasp"] += 1
        return await client.post("/v1/grasp", files={"rgb": (im["rgb"].name, im["rgb_bytes"], "image/png"),
                                                     "depth": (im["depth"].name, im["depth_bytes"], depth_type)},
                                 data={"top_k": str(top_k)})

    async def verify(client):
        p = pairs[count["verify"] % len(pairs)]
        count["verify"] += 1
        return await client.post("/v1/verify", files={
            "before": (p["before"].name, p["before_bytes"], "text/plain"),
            "after": (p["after"].name, p["after_bytes"], "text/plain")})

    async def verify_npz(client):
        p = pairs[count["verify_npz"] % len(pairs)]
        count["verify_npz"] += 1
        return await client.post("/v1/verify", files={
            "before": ("before.npz", p["before_npz"], "application/octet-stream"),
            "after": ("after.npz", p["after_npz"], "application/octet-stream")})

    async def verify_table(client):
        return await client.post("/v1/verify", files={"table": ("states.tsv", table["bytes"], "text/tab-separated-values")})

    return {"grasp": grasp, "verify": verify, "verify_npz": verify_npz, "verify_table": verify_table}


EXPECT = {"grasp": "image", "verify": "results", "verify_npz": "results", "verify_table": "results"}


async def one_request(client, send, endpoint: str) -> str:
    import httpx

    try:
        r = await send(client)
    except httpx.TimeoutException:
        return "client-timeout"
    except httpx.HTTPError as exc:
        return type(exc).__name__
    if r.status_code == 200:
        try:
            if EXPECT[endpoint] not in r.json():
                return "200-bad-body"
        except ValueError:
            return "200-not-json"
    return str(r.status_code)


def summarize(lat_ok: list[float], codes: Counter, elapsed: float, pairs_per_request: int = 1) -> dict[str, Any]:
    ok = codes.get("200", 0)
    return {"sent": sum(codes.values()), "ok": ok, "by_status": dict(sorted(codes.items())),
            "errors": sum(v for k, v in codes.items() if k != "200"), "seconds": round(elapsed, 3),
            "req_per_s": round(ok / elapsed, 2) if elapsed > 0 else None,
            "pairs_per_s": round(ok * pairs_per_request / elapsed, 2) if elapsed > 0 and pairs_per_request else None,
            "p50_ms": ms(pct(lat_ok, 50)), "p90_ms": ms(pct(lat_ok, 90)), "p99_ms": ms(pct(lat_ok, 99)),
            "max_ms": ms(max(lat_ok) if lat_ok else None)}


async def closed_loop(client, send, endpoint: str, concurrency: int, n_total: int, wall_s: float,
                      server_pid: int, pairs_per_request: int = 1) -> dict[str, Any]:
    lat_ok: list[float] = []
    codes: Counter = Counter()
    issued = 0
    before = await batch_stats(client)
    cpu_srv0, cpu_cli0, load0 = proc_cpu_s(server_pid), self_cpu_s(), loadavg()
    t0 = time.perf_counter()
    deadline = t0 + wall_s
    last_done = t0

    async def worker() -> None:
        nonlocal issued, last_done
        while issued < n_total and time.perf_counter() < deadline:
            issued += 1
            t = time.perf_counter()
            code = await one_request(client, send, endpoint)
            last_done = time.perf_counter()
            codes[code] += 1
            if code == "200":
                lat_ok.append(last_done - t)

    tasks = [asyncio.create_task(worker()) for _ in range(concurrency)]
    # in-flight requests at the deadline are let finish, bounded by the client timeout (+ margin)
    done, pending = await asyncio.wait(tasks, timeout=wall_s + client.timeout.read + 5)
    for t in pending:
        t.cancel()
    elapsed = last_done - t0
    cpu_srv1, cpu_cli1 = proc_cpu_s(server_pid), self_cpu_s()
    after = await batch_stats(client)
    out = summarize(lat_ok, codes, elapsed, pairs_per_request)
    model = "verify" if endpoint.startswith("verify") else endpoint
    if model in after:
        ds = after[model][0] - before.get(model, (0.0, 0.0))[0]
        dc = after[model][1] - before.get(model, (0.0, 0.0))[1]
        out["mean_batch"] = round(ds / dc, 2) if dc else None
    out.update({"concurrency": concurrency, "request_cap": n_total, "wall_cap_s": round(wall_s, 1),
                "stopped_by": "count" if issued >= n_total else "time", "unfinished_workers": len(pending),
                "server_cpu_pct": round(100 * (cpu_srv1 - cpu_srv0) / elapsed, 1) if cpu_srv0 is not None
                and cpu_srv1 is not None and elapsed > 0 else None,
                "client_cpu_pct": round(100 * (cpu_cli1 - cpu_cli0) / elapsed, 1) if elapsed > 0 else None,
                "loadavg_before": load0})
    return out


async def open_loop(client, send, endpoint: str, rate: float, duration_s: float, server_pid: int) -> dict[str, Any]:
    n = max(1, int(round(rate * duration_s)))
    lat_sched: list[float] = []
    lat_sent: list[float] = []
    lag: list[float] = []
    codes: Counter = Counter()
    cpu_srv0, cpu_cli0, load0 = proc_cpu_s(server_pid), self_cpu_s(), loadavg()
    t0 = time.perf_counter() + 0.05

    async def one(i: int) -> None:
        due = t0 + i / rate
        await asyncio.sleep(max(0.0, due - time.perf_counter()))
        start = time.perf_counter()
        code = await one_request(client, send, endpoint)
        end = time.perf_counter()
        codes[code] += 1
        lag.append(start - due)
        if code == "200":
            lat_sched.append(end - due)
            lat_sent.append(end - start)

    tasks = [asyncio.create_task(one(i)) for i in range(n)]
    done, pending = await asyncio.wait(tasks, timeout=duration_s + client.timeout.read + 5)
    for t in pending:
        t.cancel()
    elapsed = time.perf_counter() - t0
    out = summarize(lat_sched, codes, elapsed)
    out.update({"rate_req_per_s": rate, "planned": n, "unfinished": len(pending),
                "p50_ms_from_send": ms(pct(lat_sent, 50)), "p99_ms_from_send": ms(pct(lat_sent, 99)),
                "send_lag_p99_ms": ms(pct(lag, 99)), "latency_from": "scheduled send time",
                "server_cpu_pct": round(100 * (proc_cpu_s(server_pid) - cpu_srv0) / elapsed, 1)
                if cpu_srv0 is not None else None,
                "client_cpu_pct": round(100 * (self_cpu_s() - cpu_cli0) / elapsed, 1), "loadavg_before": load0})
    return out


async def run_load(args, base: str, inputs: dict[str, Any], server_pid: int, console) -> dict[str, Any]:
    import httpx

    send = senders(inputs, args.top_k)
    limits = httpx.Limits(max_connections=max(args.concurrency) + 8, max_keepalive_connections=max(args.concurrency) + 8)
    out: dict[str, Any] = {"closed_loop": {"grasp": [], "verify": []}}
    async with httpx.AsyncClient(base_url=base, timeout=httpx.Timeout(args.timeout + 20, connect=5.0),
                                 limits=limits, trust_env=False) as client:
        for ep in ("grasp", "verify", "verify_npz", "verify_table"):  # warm-up, not measured
            for _ in range(args.warmup):
                await one_request(client, send[ep], ep)
        budget_end = time.perf_counter() + args.budget_s
        levels = [(ep, c) for ep in ("grasp", "verify") for c in args.concurrency]
        reserve = args.open_s + 2 * args.table_s + 6  # kept for the open loop, the table and binary runs
        for i, (ep, c) in enumerate(levels):
            left = budget_end - reserve - time.perf_counter()
            wall = max(1.0, min(args.level_s, left / (len(levels) - i)))
            n_total = min(args.per_worker * c, args.cap)
            r = await closed_loop(client, send[ep], ep, c, n_total, wall, server_pid)
            out["closed_loop"][ep].append(r)
            console.print(f"  {ep:6s} c={c:<3d} {r['ok']:4d} ok {r['errors']:3d} err  {r['req_per_s']} req/s  "
                          f"p50 {r['p50_ms']} ms  p99 {r['p99_ms']} ms  batch {r.get('mean_batch')}  "
                          f"({r['stopped_by']}, {r['seconds']} s, load {loadavg()[:1]})")
        r = await open_loop(client, send["grasp"], "grasp", args.rate, args.open_s, server_pid)
        out["open_loop_grasp"] = r
        console.print(f"  open loop grasp {args.rate} req/s: {r['ok']}/{r['planned']} ok, p50 {r['p50_ms']} ms, "
                      f"p99 {r['p99_ms']} ms")
        tab = inputs["table"]
        r = await closed_loop(client, send["verify_table"], "verify_table", args.table_concurrency,
                              args.cap, args.table_s, server_pid, pairs_per_request=tab["pairs"])
        r["pairs_per_request"] = tab["pairs"]
        out["verify_table"] = r
        console.print(f"  verify table ({tab['pairs']} pairs/request) c={args.table_concurrency}: "
                      f"{r['pairs_per_s']} pairs/s, p50 {r['p50_ms']} ms")
        r = await closed_loop(client, send["verify_npz"], "verify_npz", args.npz_concurrency, args.cap * 4,
                              args.table_s, server_pid)
        out["verify_npz"] = r
        console.print(f"  verify binary scans c={args.npz_concurrency}: {r['pairs_per_s']} pairs/s, "
                      f"p50 {r['p50_ms']} ms, p99 {r['p99_ms']} ms, batch {r.get('mean_batch')}")
        out["budget_s"] = args.budget_s
    return out


# --- report ---------------------------------------------------------------------------------------------

def figures(report: dict[str, Any]) -> dict[str, Any]:
    cl, ip = report["load"]["closed_loop"], report["in_process"]

    def peak(rows, key):
        rows = [r for r in rows if r.get(key) is not None]
        return max(rows, key=lambda r: r[key]) if rows else None

    pg, pv = peak(cl["grasp"], "req_per_s"), peak(cl["verify"], "pairs_per_s")
    ol = report["load"]["open_loop_grasp"]
    share = pg["req_per_s"] / ip["grasp"]["per_s"] if pg and ip["grasp"]["per_s"] else None
    vshare = pv["pairs_per_s"] / ip["verify"]["pairs_per_s"] if pv and ip["verify"]["pairs_per_s"] else None
    tab = report["load"]["verify_table"]
    f = {
        "grasp_open_loop_p50_ms": ol["p50_ms"], "grasp_open_loop_p99_ms": ol["p99_ms"],
        "grasp_open_loop_ok": f"{ol['ok']}/{ol['planned']}",
        "grasp_p99_target_met": ol["p99_ms"] is not None and ol["p99_ms"] < TARGETS["grasp_p99_ms_at_10rps"]
        and ol["ok"] == ol["planned"],
        "grasp_peak_req_per_s": pg["req_per_s"] if pg else None, "grasp_peak_at_concurrency": pg["concurrency"] if pg else None,
        "grasp_inprocess_per_s": ip["grasp"]["per_s"],
        "grasp_peak_share_of_inprocess": round(share, 3) if share is not None else None,
        "grasp_share_target_met": share is not None and share >= TARGETS["grasp_peak_share_of_inprocess"],
        "verify_peak_pairs_per_s": pv["pairs_per_s"] if pv else None,
        "verify_peak_at_concurrency": pv["concurrency"] if pv else None,
        "verify_inprocess_pairs_per_s": ip["verify"]["pairs_per_s"],
        "verify_peak_share_of_inprocess": round(vshare, 3) if vshare is not None else None,
        "verify_pairs_target_met": bool(pv) and pv["pairs_per_s"] >= TARGETS["verify_pairs_per_s"],
        "verify_table_pairs_per_s": tab["pairs_per_s"],
        "verify_npz_pairs_per_s": report["load"]["verify_npz"]["pairs_per_s"],
        "verify_npz_inprocess_pairs_per_s": ip["verify_npz"]["pairs_per_s"],
        "verify_any_form_target_met": max(x or 0 for x in (pv["pairs_per_s"] if pv else 0, tab["pairs_per_s"],
                                          report["load"]["verify_npz"]["pairs_per_s"])) >= TARGETS["verify_pairs_per_s"],
        "verify_table_inprocess_pairs_per_s": ip["verify_table"]["pairs_per_s"],
        "errors_total": sum(r["errors"] for rows in cl.values() for r in rows) + ol["errors"] + tab["errors"]
        + report["load"]["verify_npz"]["errors"],
    }
    return f


def print_report(report: dict[str, Any], console) -> None:
    from rich.table import Table

    t = Table(title=f"graspkit serve load test (loopback, {report['machine']['cpu_count']} CPUs, load "
                    f"{report['machine']['loadavg_start']} -> {report['machine']['loadavg_end']}; "
                    f"max_batch {report['settings']['max_batch']}, max_wait_ms {report['settings']['max_wait_ms']})")
    for col in ("endpoint", "conc.", "ok", "errors", "req/s", "pairs/s", "p50 ms", "p99 ms", "batch", "srv CPU %",
                "cli CPU %", "stop"):
        t.add_column(col, justify="right" if col not in ("endpoint", "stop") else "left")
    cl = report["load"]["closed_loop"]
    for ep in ("grasp", "verify"):
        for r in cl[ep]:
            errs = ", ".join(f"{k}:{v}" for k, v in r["by_status"].items() if k != "200") or "0"
            t.add_row(f"/v1/{ep}", str(r["concurrency"]), str(r["ok"]), errs, str(r["req_per_s"]),
                      str(r["pairs_per_s"] if ep == "verify" else "-"), str(r["p50_ms"]), str(r["p99_ms"]),
                      str(r.get("mean_batch")), str(r["server_cpu_pct"]), str(r["client_cpu_pct"]),
                      f"{r['stopped_by']} {r['seconds']} s")
    ol = report["load"]["open_loop_grasp"]
    t.add_row(f"/v1/grasp open {ol['rate_req_per_s']}/s", "-", f"{ol['ok']}/{ol['planned']}", str(ol["errors"]),
              str(ol["req_per_s"]), "-", str(ol["p50_ms"]), str(ol["p99_ms"]), "-", str(ol["server_cpu_pct"]),
              str(ol["client_cpu_pct"]), f"{ol['seconds']:.1f} s")
    tb = report["load"]["verify_table"]
    t.add_row(f"/v1/verify table x{tb['pairs_per_request']}", str(tb["concurrency"]), str(tb["ok"]), str(tb["errors"]),
              str(tb["req_per_s"]), str(tb["pairs_per_s"]), str(tb["p50_ms"]), str(tb["p99_ms"]),
              str(tb.get("mean_batch")), str(tb["server_cpu_pct"]), str(tb["client_cpu_pct"]),
              f"{tb['stopped_by']} {tb['seconds']} s")
    nz = report["load"]["verify_npz"]
    t.add_row("/v1/verify binary scans", str(nz["concurrency"]), str(nz["ok"]), str(nz["errors"]),
              str(nz["req_per_s"]), str(nz["pairs_per_s"]), str(nz["p50_ms"]), str(nz["p99_ms"]),
              str(nz.get("mean_batch")), str(nz["server_cpu_pct"]), str(nz["client_cpu_pct"]),
              f"{nz['stopped_by']} {nz['seconds']} s")
    ip = report["in_process"]
    t.add_row("in-process grasp", "1", str(ip["grasp"]["n"]), "-", str(ip["grasp"]["per_s"]), "-",
              str(ip["grasp"]["p50_ms"]), str(ip["grasp"]["p99_ms"]), "-", "-", "-", f"{ip['grasp']['seconds']} s")
    t.add_row("in-process verify", "1", str(ip["verify"]["n"]), "-", str(ip["verify"]["pairs_per_s"]),
              str(ip["verify"]["pairs_per_s"]), str(ip["verify"]["p50_ms"]), str(ip["verify"]["p99_ms"]), "-", "-",
              "-", f"{ip['verify']['seconds']} s")
    t.add_row(f"in-process verify table x{ip['verify_table']['pairs_per_table']}", "1", str(ip["verify_table"]["n_tables"]),
              "-", "-", str(ip["verify_table"]["pairs_per_s"]), "-", "-", "-", "-", "-", f"{ip['verify_table']['seconds']} s")
    t.add_row("in-process verify binary", "1", str(ip["verify_npz"]["n"]), "-", "-", str(ip["verify_npz"]["pairs_per_s"]),
              "-", "-", "-", "-", "-", f"{ip['verify_npz']['seconds']} s")
    console.print(t)

    f = report["figures"]
    ft = Table(title="issue 18 figures")
    for col in ("figure", "measured", "target", "met?"):
        ft.add_column(col)
    ft.add_row("/v1/grasp p99 at 10 req/s (640x480 RGB-D)", f"{f['grasp_open_loop_p99_ms']} ms (p50 "
               f"{f['grasp_open_loop_p50_ms']} ms, {f['grasp_open_loop_ok']} ok)", "< 60 ms",
               "met" if f["grasp_p99_target_met"] else "short")
    ft.add_row("/v1/grasp peak throughput / in-process",
               f"{f['grasp_peak_req_per_s']} / {f['grasp_inprocess_per_s']} req/s = "
               f"{None if f['grasp_peak_share_of_inprocess'] is None else round(100 * f['grasp_peak_share_of_inprocess'], 1)} %"
               f" (c={f['grasp_peak_at_concurrency']})", ">= 80 %", "met" if f["grasp_share_target_met"] else "short")
    ft.add_row("/v1/verify pairs/s (two scans per request)",
               f"{f['verify_peak_pairs_per_s']} (c={f['verify_peak_at_concurrency']}; in-process "
               f"{f['verify_inprocess_pairs_per_s']})", ">= 200", "met" if f["verify_pairs_target_met"] else "short")
    ft.add_row("/v1/verify pairs/s (state table per request)",
               f"{f['verify_table_pairs_per_s']} (in-process {f['verify_table_inprocess_pairs_per_s']})", ">= 200",
               "met" if (f["verify_table_pairs_per_s"] or 0) >= 200 else "short")
    ft.add_row("/v1/verify pairs/s (two binary .npz scans per request)",
               f"{f['verify_npz_pairs_per_s']} (in-process {f['verify_npz_inprocess_pairs_per_s']})", ">= 200",
               "met" if (f["verify_npz_pairs_per_s"] or 0) >= 200 else "short")
    ft.add_row("errors (all load runs)", str(f["errors_total"]), "-", "-")
    console.print(ft)


# --- main -----------------------------------------------------------------------------------------------

def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", type=Path, help="write every figure, the settings and the machine here")
    ap.add_argument("--quick", action="store_true", help="smoke run (~1 min): fewer levels, requests and seconds")
    ap.add_argument("--max-batch", type=int, default=8, help="passed to graspkit serve (default 8)")
    ap.add_argument("--max-wait-ms", type=float, default=5.0, help="passed to graspkit serve (default 5)")
    ap.add_argument("--queue", type=int, default=32, help="passed to graspkit serve --queue (default 32)")
    ap.add_argument("--timeout", type=float, default=10.0, help="passed to graspkit serve --timeout (default 10 s)")
    ap.add_argument("--workers", type=int, default=1, help="passed to graspkit serve --workers (default 1)")
    ap.add_argument("--backend", choices=("auto", "torch", "onnx"), default="auto",
                    help="passed to graspkit serve; the in-process figures use the same (auto = onnx on the CPU)")
    ap.add_argument("--concurrency", default="1,2,4,8,16,32", help="closed-loop levels (comma-separated)")
    ap.add_argument("--per-worker", type=int, default=40, help="requests per worker per level ...")
    ap.add_argument("--cap", type=int, default=200, help="... at most this many per level")
    ap.add_argument("--level-s", type=float, default=20.0, help="wall-clock cap per closed-loop level")
    ap.add_argument("--budget-s", type=float, default=170.0,
                    help="wall-clock budget of all load runs together (levels get shorter caps when it runs short)")
    ap.add_argument("--rate", type=float, default=10.0, help="open-loop rate on /v1/grasp (req/s)")
    ap.add_argument("--open-s", type=float, default=10.0, help="open-loop duration (s)")
    ap.add_argument("--table-s", type=float, default=6.0, help="state-table verify run duration cap (s)")
    ap.add_argument("--table-concurrency", type=int, default=2)
    ap.add_argument("--npz-concurrency", type=int, default=8, help="concurrency of the binary-scan verify run")
    ap.add_argument("--table-states", type=int, default=9, help="states in the state table (pairs = states - 1)")
    ap.add_argument("--inproc-s", type=float, default=6.0, help="wall-clock cap of each in-process measurement")
    ap.add_argument("--inproc-n", type=int, default=200, help="request cap of each in-process measurement")
    ap.add_argument("--scenes", type=int, default=4, help="distinct RGB-D scenes cycled through")
    ap.add_argument("--sequences", type=int, default=2, help="container sequences (3 scan pairs each)")
    ap.add_argument("--depth-format", choices=("png", "tiff"), default="png",
                    help="16-bit PNG in mm (default) or float TIFF in metres")
    ap.add_argument("--top-k", type=int, default=5)
    ap.add_argument("--warmup", type=int, default=3, help="unmeasured requests per endpoint after ready")
    ap.add_argument("--start-timeout", type=float, default=90.0, help="seconds to wait for /readyz")
    ap.add_argument("--work", type=Path, help="folder for the input files (default: a temporary folder)")
    args = ap.parse_args(argv)
    if args.quick:
        for k, v in {"concurrency": "1,4,16", "per_worker": 10, "cap": 40, "level_s": 5.0, "budget_s": 40.0,
                     "open_s": 4.0, "table_s": 3.0, "inproc_s": 2.5, "inproc_n": 40, "scenes": 2, "sequences": 1,
                     "warmup": 2}.items():
            if getattr(args, k) == ap.get_default(k):
                setattr(args, k, v)
    args.concurrency = [int(c) for c in str(args.concurrency).split(",") if c.strip()]
    if not args.concurrency or min(args.concurrency) < 1 or max(args.concurrency) > 256:
        ap.error("--concurrency: 1..256 each")
    if args.cap < 1 or args.per_worker < 1 or args.level_s <= 0 or args.rate <= 0 or args.table_states < 2:
        ap.error("caps, durations and the rate must be positive (--table-states >= 2)")
    return args


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("COLUMNS", "200")
    from rich.console import Console

    args = parse_args(argv)
    console = Console()
    t_start = time.perf_counter()
    steal0 = cpu_steal_ticks()
    report: dict[str, Any] = {
        "benchmark": "serve_load", "issue": 18,
        "date_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "machine": {"cpu_count": os.cpu_count(), "cpu_model": cpu_model(), "platform": platform.platform(),
                    "loadavg_start": loadavg()},
        "commit": git_commit(),
        "settings": {"host": HOST, "models": ["grasp-default", "verify-default"], "device": "cpu",
                     "max_batch": args.max_batch, "max_wait_ms": args.max_wait_ms, "queue": args.queue,
                     "timeout_s": args.timeout, "workers": args.workers, "backend": args.backend,
                     "table_states": args.table_states, "npz_concurrency": args.npz_concurrency,
                     "concurrency": args.concurrency, "per_worker": args.per_worker,
                     "cap": args.cap, "level_s": args.level_s, "budget_s": args.budget_s, "rate": args.rate,
                     "open_s": args.open_s, "table_s": args.table_s, "table_concurrency": args.table_concurrency,
                     "inproc_s": args.inproc_s, "inproc_n": args.inproc_n, "scenes": args.scenes,
                     "sequences": args.sequences, "depth_format": args.depth_format, "top_k": args.top_k,
                     "image": "640x480 (640x640 render, middle 480 rows)", "quick": args.quick},
        "targets": TARGETS,
    }
    tmp = None
    if args.work is None:
        tmp = tempfile.TemporaryDirectory(prefix="graspkit-serve-load-")
        work = Path(tmp.name)
    else:
        work = args.work
    proc = None
    try:
        console.print("preparing inputs ...")
        t = time.perf_counter()
        inputs = make_inputs(work, args.scenes, args.sequences, args.depth_format, args.table_states)
        report["inputs"] = {
            "seconds": round(time.perf_counter() - t, 1),
            "images": [{"object": im["object"], "valid_depth": im["valid_depth"], "rgb_kb": len(im["rgb_bytes"]) // 1024,
                        "depth_kb": len(im["depth_bytes"]) // 1024} for im in inputs["images"]],
            "scan_pairs": len(inputs["pairs"]),
            "scan_kb": [len(p["before_bytes"]) // 1024 for p in inputs["pairs"]],
            "table_pairs": inputs["table"]["pairs"], "table_kb": len(inputs["table"]["bytes"]) // 1024}

        console.print("in-process predictors ...")
        report["in_process"] = inprocess(inputs, args.inproc_s, args.inproc_n, args.top_k,
                                         "onnx" if args.backend == "auto" else args.backend)
        report["machine"]["torch_threads"] = report["in_process"]["torch_threads"]
        ip = report["in_process"]
        console.print(f"  grasp {ip['grasp']['per_s']} /s (p50 {ip['grasp']['p50_ms']} ms), verify "
                      f"{ip['verify']['pairs_per_s']} pairs/s, table {ip['verify_table']['pairs_per_s']} pairs/s")

        port = free_port()
        base = f"http://{HOST}:{port}"
        log_path = work / "serve.log"
        console.print(f"starting graspkit serve on {base} ...")
        proc = start_server(args, port, log_path)
        report["server"] = {"command": [Path(proc.cmd[0]).name] + proc.cmd[1:], "port": port}  # type: ignore[attr-defined]
        report["server"]["ready_s"] = round(wait_ready(proc, base, args.start_timeout, log_path), 2)
        console.print(f"  ready in {report['server']['ready_s']} s; closed loop (load {loadavg()}):")
        report["load"] = asyncio.run(run_load(args, base, inputs, proc.pid, console))
    finally:
        if proc is not None:
            report.setdefault("server", {})["exit"] = stop_server(proc)
            try:
                log_text = (work / "serve.log").read_text()
                report["server"]["log_tail"] = log_text[-2000:]
                report["server"]["log_has_traceback"] = "Traceback" in log_text
            except OSError:
                pass
        report["machine"]["loadavg_end"] = loadavg()
        steal1 = cpu_steal_ticks()
        if steal0 is not None and steal1 is not None:
            report["machine"]["cpu_steal_s"] = round((steal1 - steal0) / os.sysconf("SC_CLK_TCK"), 2)
        report["total_s"] = round(time.perf_counter() - t_start, 1)
        if tmp is not None:
            tmp.cleanup()
        if args.json and "load" not in report:  # a failed run still leaves what it measured
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(report, indent=2, default=str) + "\n")

    report["figures"] = figures(report)
    report["versions"] = versions()
    print_report(report, console)
    ex = report["server"]["exit"]
    console.print(f"server stopped: {ex}; total {report['total_s']} s; load average {report['machine']['loadavg_start']}"
                  f" -> {report['machine']['loadavg_end']}; CPU steal {report['machine'].get('cpu_steal_s')} s")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2, default=str) + "\n")
        console.print(f"wrote {args.json}")
    return 0 if ex.get("exited", True) and not ex.get("killed") else 1


if __name__ == "__main__":
    sys.exit(main())
