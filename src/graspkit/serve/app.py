"""``graspkit serve``: the jobs as an HTTP service a cell controller calls (FastAPI + uvicorn).

Models are loaded and warmed once at start (``--models``, names or bundle folders given on the
command line only: no request can name a server-side path). Each model has one worker thread fed
by a bounded queue: it takes up to ``max_batch`` requests that arrive within ``max_wait_ms`` and
answers them together (verify and material run them as one network batch; grasp and points one
after the other, their pre-processing being per image). A full queue answers 503 with
``Retry-After``; a request waits at most ``timeout_s``.

Uploads go through the same readers and checks as the CLI (they are written to a private
temporary folder first), so bad input gets the CLI's clear message as a 4xx JSON error naming
the field, never a traceback page.
"""



import logging
import queue
import tempfile
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

#: endpoint -> the job whose model serves it
DEFAULT_MODELS = ("grasp-default", "verify-default", "material-default", "points-conveyor")


@dataclass
class ServeSettings:
    """What a run of the service was started with (reported by ``/v1/models``)."""

    models: tuple[str, ...] = DEFAULT_MODELS
    max_batch: int = 8          # requests answered together at most
    max_wait_ms: float = 5.0    # how long a worker waits for more requests to batch
    queue_size: int = 32        # requests waiting per model before 503
    timeout_s: float = 10.0     # the longest a request waits for its answer
    max_body_mb: float = 32.0   # larger uploads are refused (413), whether they say their length or not
    upload_timeout_s: float = 10.0  # a client that takes longer to send its request body gets 408
    token: str | None = None    # bearer token; None = no authentication
    device: str = "auto"
    backend: str = "auto"       # auto = onnxruntime on the CPU (measured faster there), torch on CUDA
    threads: int | None = None  # intra-op threads per model (None: the runtime's default)

    def __post_init__(self) -> None:
        from graspkit.nn.contract import check_number

        if self.threads is not None:
            check_number("threads", self.threads, 1, 1024, integer=True)
        if self.backend not in ("auto", "torch", "onnx"):
            raise ValueError(f"backend must be auto, torch or onnx, got {self.backend!r}")

        check_number("max_batch", self.max_batch, 1, 1024, integer=True)
        check_number("max_wait_ms", self.max_wait_ms, 0, 1000)
        check_number("queue_size", self.queue_size, 1, 100_000, integer=True)
        check_number("timeout_s", self.timeout_s, 0, 3600, open_low=True)
        check_number("max_body_mb", self.max_body_mb, 0, 4096, open_low=True)
        check_number("upload_timeout_s", self.upload_timeout_s, 0, 3600, open_low=True)


class QueueFull(Exception):
    pass


@dataclass
class _Job:
    work: Any
    future: Future = field(default_factory=Future)


class Batcher:
    """One model's bounded queue and worker: ``submit(work)`` returns a Future of its answer."""

    def __init__(self, name: str, run_batch: Callable[[list[Any]], list[Any]], settings: ServeSettings,
                 metrics: "Metrics") -> None:
        self.name, self.run_batch, self.settings, self.metrics = name, run_batch, settings, metrics
        self.queue: queue.Queue[_Job | None] = queue.Queue(maxsize=settings.queue_size)
        self.thread = threading.Thread(target=self._loop, name=f"graspkit-serve-{name}", daemon=True)
        self.thread.start()

    def submit(self, work: Any) -> Future:
        job = _Job(work)
        try:
            self.queue.put_nowait(job)
        except queue.Full:
            raise QueueFull(self.name) from None
        self.metrics.queue_depth.labels(self.name).set(self.queue.qsize())
        return job.future

    def close(self) -> None:
        """Answer what is queued, then stop (graceful shutdown drains in-flight requests)."""
        self.queue.put(None)
        self.thread.join(timeout=self.settings.timeout_s + 5)

    def _loop(self) -> None:
        while True:
            first = self.queue.get()
            if first is None:
                return
            jobs, deadline, stop = [first], time.perf_counter() + self.settings.max_wait_ms / 1e3, False
            while len(jobs) < self.settings.max_batch:
                try:
                    job = self.queue.get(timeout=max(0.0, deadline - time.perf_counter()))
                except queue.Empty:
                    break
                if job is None:
                    stop = True
                    break
                jobs.append(job)
            self.metrics.batch_size.labels(self.name).observe(len(jobs))
            self.metrics.queue_depth.labels(self.name).set(self.queue.qsize())
            try:
                answers = self.run_batch([j.work for j in jobs])
                for j, a in zip(jobs, answers):
                    j.future.set_exception(a) if isinstance(a, BaseException) else j.future.set_result(a)
            except BaseException as exc:  # one bad batch answers every request in it, the worker goes on
                for j in jobs:
                    if not j.future.done():
                        j.future.set_exception(exc)
            if stop:
                return


class Metrics:
    """Prometheus counters and histograms of one service (its own registry, so tests can run several)."""

    def __init__(self) -> None:
        from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram

        self.registry = CollectorRegistry()
        self.requests = Counter("graspkit_requests", "Requests by endpoint and status code", ["endpoint", "status"],
                                registry=self.registry)
        self.latency = Histogram("graspkit_request_seconds", "Request latency", ["endpoint"], registry=self.registry,
                                 buckets=(0.005, 0.01, 0.02, 0.03, 0.045, 0.06, 0.09, 0.15, 0.3, 0.6, 1.2, 3, 10))
        self.queue_depth = Gauge("graspkit_queue_depth", "Requests waiting per model", ["model"], registry=self.registry)
        self.batch_size = Histogram("graspkit_batch_size", "Requests answered together", ["model"],
                                    registry=self.registry, buckets=(1, 2, 4, 8, 16, 32, 64))


class Guard:
    """ASGI middleware in front of every request: the bearer token, the declared body size, a
    logged 500 (never a traceback page) for a bug, and the request's count and latency in the
    metrics. A plain ASGI class rather than ``@app.middleware``: Starlette's BaseHTTPMiddleware
    costs a task and a wrapped stream per request (15 % of the event loop's time under load).
    Metrics label the served paths by name and any other path as ``other`` (no label per random URL)."""

    PATHS = ("/healthz", "/readyz", "/metrics", "/v1/models", "/v1/grasp", "/v1/verify", "/v1/material",
             "/v1/points", "/v1/scene/plan", "/docs", "/openapi.json")

    def __init__(self, app, settings: ServeSettings, metrics: "Metrics") -> None:
        self.app, self.settings, self.metrics = app, settings, metrics

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        t0 = time.perf_counter()
        path = scope["path"]
        endpoint = path if path in self.PATHS else "other"
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", ())}
        status = {"code": 500, "started": False}

        async def recorded_send(message) -> None:
            if message["type"] == "http.response.start":
                status["code"], status["started"] = message["status"], True
            await send(message)

        error = _error_response
        s = self.settings
        length = headers.get("content-length", "")
        if s.token and path.startswith("/v1/") and headers.get("authorization", "") != f"Bearer {s.token}":
            await error(401, "missing or wrong bearer token", "authorization")(scope, receive, recorded_send)
        elif length.isdigit() and int(length) > s.max_body_mb * 2**20:
            await error(413, f"the request is {int(length) / 2**20:.1f} MB; at most {s.max_body_mb} MB",
                        "content-length")(scope, receive, recorded_send)
        else:
            try:
                await self.app(scope, receive, recorded_send)
            except Exception:  # a real bug: logged with its traceback here, a plain 500 for the client
                log.exception("serving %s", path)
                if not status["started"]:
                    await error(500, "internal error (logged by the server)")(scope, receive, recorded_send)
        self.metrics.requests.labels(endpoint, str(status["code"])).inc()
        self.metrics.latency.labels(endpoint).observe(time.perf_counter() - t0)


class UploadGuard:
    """ASGI middleware bounding what a client sends: the whole request body must arrive within
    ``seconds`` of the request's start (else 408: a trickling upload cannot hold a connection) and
    hold at most ``max_mb`` (else 413, counted as the bytes arrive: a chunked upload has no
    Content-Length to check beforehand). Both are raised as HTTPExceptions from ``receive``, which
    FastAPI's body parsing passes on to the service's JSON error handler."""

    def __init__(self, app, seconds: float, max_mb: float) -> None:
        self.app, self.seconds, self.max_mb = app, seconds, max_mb

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        import asyncio

        from starlette.exceptions import HTTPException

        loop = asyncio.get_running_loop()
        deadline, limit = loop.time() + self.seconds, self.max_mb * 2**20
        done, size = False, 0

        async def bounded_receive():
            nonlocal done, size
            if done:  # the body is in: what follows (a disconnect) may take as long as it takes
                return await receive()
            try:
                message = await asyncio.wait_for(receive(), max(deadline - loop.time(), 0.0))
            except asyncio.TimeoutError:
                raise HTTPException(408, f"the request body did not arrive within {self.seconds:g} s") from None
            if message["type"] == "http.request":
                size += len(message.get("body", b""))
                if size > limit:
                    raise HTTPException(413, f"the request body exceeds {self.max_mb:g} MB")
            done = message["type"] != "http.request" or not message.get("more_body", False)
            return message

        await self.app(scope, bounded_receive, send)


def _save_upload(folder: Path, name: str, data: bytes, filename: str | None) -> Path:
    """An upload as a file of the private request folder, keeping only a safe suffix of its name."""
    path = folder / f"{name}{_suffix(filename) or ''}"
    path.write_bytes(data)
    return path


def create_app(settings: ServeSettings | None = None, predictors: dict[str, Any] | None = None):
    """The ASGI app. ``predictors`` (endpoint -> loaded Predictor) replaces loading ``settings.models``."""
    from fastapi import FastAPI, File, Form, UploadFile
    from fastapi.exceptions import RequestValidationError
    from fastapi.responses import JSONResponse, PlainTextResponse

    from graspkit.serve import schemas

    ERRORS = {code: {"model": schemas.Error, "description": what} for code, what in (
        (401, "missing or wrong bearer token"), (404, "no model of this job is served"),
        (408, "the request body came too slowly"), (413, "the request is too large"),
        (422, "bad input: the message names the field (and the line inside an upload)"),
        (503, "the model's queue is full (Retry-After)"), (504, "no answer within the timeout"))}
    settings = settings or ServeSettings()
    metrics = Metrics()
    loaded = predictors if predictors is not None else load_models(settings)
    batchers = {ep: Batcher(ep, _runner(ep, p), settings, metrics) for ep, p in loaded.items()}
    batchers["scene"] = Batcher("scene", _scene_runner(), settings, metrics)  # geometry only: no model to load
    from contextlib import asynccontextmanager

    @asynccontextmanager
    async def lifespan(_app):
        yield
        for b in batchers.values():  # graceful shutdown: what is queued is answered first
            b.close()

    app = FastAPI(title="graspkit", version=_version(), docs_url="/docs", lifespan=lifespan)
    app.add_middleware(UploadGuard, seconds=settings.upload_timeout_s, max_mb=settings.max_body_mb)
    app.state.settings, app.state.batchers, app.state.metrics = settings, batchers, metrics

    error = _error_response

    app.add_middleware(Guard, settings=settings, metrics=metrics)  # outermost: sees every answer

    from starlette.exceptions import HTTPException as StarletteHTTPException

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request, exc: StarletteHTTPException):  # malformed multipart, unknown path, ...
        return error(exc.status_code, str(exc.detail), "body" if exc.status_code in (400, 408, 413) else None,
                     getattr(exc, "headers", None))

    @app.exception_handler(RequestValidationError)
    async def bad_request(request, exc: RequestValidationError):
        first = exc.errors()[0] if exc.errors() else {}
        where = ".".join(str(p) for p in first.get("loc", ()) if p not in ("body", "query", "form"))
        return error(422, first.get("msg", "invalid request"), where or None)

    async def answer(endpoint: str, work: Any):
        import asyncio

        if endpoint not in batchers:
            return error(404, f"no {endpoint} model is served (start `graspkit serve --models ...` with one)", "model")
        try:
            future = batchers[endpoint].submit(work)
        except QueueFull:
            return error(503, f"the {endpoint} queue is full; try again", None, {"Retry-After": "1"})
        try:
            result = await asyncio.wait_for(asyncio.wrap_future(future), settings.timeout_s)
        except asyncio.TimeoutError:
            return error(504, f"no answer within {settings.timeout_s} s", None)
        except (ValueError, FileNotFoundError) as exc:  # DataFormatError and InputError are ValueErrors
            return error(422, str(exc), getattr(exc, "field", None))
        return result  # validated against the endpoint's response model (schemas.ANSWERS) on the way out

    @app.get("/healthz")
    async def healthz():  # pid: which worker answered (``--workers N``)
        import os

        return {"status": "ok", "pid": os.getpid()}

    @app.get("/readyz")
    async def readyz():
        alive = {ep: b.thread.is_alive() for ep, b in batchers.items()}
        ok = all(alive.values()) and bool(alive)
        return JSONResponse({"ready": ok, "models": alive}, status_code=200 if ok else 503)

    @app.get("/metrics")
    async def prometheus():
        from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

        return PlainTextResponse(generate_latest(metrics.registry).decode(), media_type=CONTENT_TYPE_LATEST)

    @app.get("/v1/models", response_model=schemas.ModelsAnswer)
    async def models():
        return {"models": {ep: _describe(p) for ep, p in loaded.items()}, "settings": {
            k: v for k, v in asdict(settings).items() if k != "token"}}

    @app.post("/v1/grasp", response_model=schemas.ANSWERS["grasp"], responses=ERRORS)
    async def grasp(rgb: UploadFile = File(...), depth: UploadFile = File(...),
                    depth_scale: float | None = Form(None), top_k: int = Form(5),
                    intrinsics: str | None = Form(None), camera_pose: str | None = Form(None)):
        if not 1 <= top_k <= 100:
            return error(422, f"expected 1..100, got {top_k}", "top_k")
        if depth_scale is not None and not 0 < depth_scale <= 10:
            return error(422, f"metres per depth unit: expected (0, 10], got {depth_scale}", "depth_scale")
        return await answer("grasp", {"rgb": (await rgb.read(), rgb.filename), "depth": (await depth.read(), depth.filename),
                                      "depth_scale": depth_scale, "top_k": top_k, "intrinsics": intrinsics,
                                      "camera_pose": camera_pose})

    @app.post("/v1/verify", response_model=schemas.ANSWERS["verify"], responses=ERRORS)
    async def verify(before: UploadFile | None = File(None), after: UploadFile | None = File(None),
                     table: UploadFile | None = File(None)):
        if table is not None and (before or after):
            return error(422, "give either a state table or two scans, not both", "table")
        if table is None and not (before and after):
            return error(422, "give two scan files (before, after) or a state table", "before" if not before else "after")
        work = {"table": (await table.read(), table.filename)} if table is not None else {
            "before": (await before.read(), before.filename), "after": (await after.read(), after.filename)}
        return await answer("verify", work)

    @app.post("/v1/scene/plan", response_model=schemas.ANSWERS["scene"], responses=ERRORS)
    async def scene_plan(cloud: UploadFile = File(...), pose: str | None = Form(None), config: str | None = Form(None),
                         intrinsics: str | None = Form(None), depth_scale: float | None = Form(None)):
        return await answer("scene", {"cloud": (await cloud.read(), cloud.filename), "pose": pose, "config": config,
                                      "intrinsics": intrinsics, "depth_scale": depth_scale})

    @app.post("/v1/material", response_model=schemas.ANSWERS["material"], responses=ERRORS)
    async def material(image: UploadFile = File(...)):
        return await answer("material", {"image": (await image.read(), image.filename)})

    @app.post("/v1/points", response_model=schemas.ANSWERS["points"], responses=ERRORS)
    async def points(image: UploadFile = File(...)):
        return await answer("points", {"image": (await image.read(), image.filename)})

    return app


#: how ``graspkit serve --workers N`` hands its settings to the worker processes it starts
SETTINGS_ENV = "GRASPKIT_SERVE_SETTINGS"


def settings_to_environment(settings: ServeSettings, token_file: str | None) -> str:
    """The settings as JSON for :data:`SETTINGS_ENV`: the token stays in its file (a worker reads
    it there), out of the environment other processes of the user can read."""
    import json

    d = {k: v for k, v in asdict(settings).items() if k != "token"}
    d["models"] = list(settings.models)
    d["token_file"] = token_file
    return json.dumps(d)


def app_from_environment():
    """The app of one worker of ``graspkit serve --workers N`` (uvicorn's supervisor imports this
    factory in each worker process it starts, and starts a new one when a worker dies)."""
    import json
    import os

    from graspkit.io.textfile import read_text

    d = json.loads(os.environ[SETTINGS_ENV])
    token_file = d.pop("token_file", None)
    d["models"] = tuple(d["models"])
    token = read_text(token_file).strip() if token_file else None
    return create_app(ServeSettings(**d, token=token))


def load_models(settings: ServeSettings) -> dict[str, Any]:
    """Load and warm every ``--models`` entry once; two models of one job are refused."""
    from graspkit.models.registry import load

    out: dict[str, Any] = {}
    from graspkit.nn.export import set_onnx_spinning

    set_onnx_spinning(False)  # the sessions share the cores with the event loop (graspkit.nn.export)
    backend = settings.backend
    if backend == "auto":
        from graspkit.runtime import resolve_device

        backend = "onnx" if resolve_device(settings.device).type == "cpu" else "torch"
    for name in settings.models:
        p = load(name, device=settings.device, backend=backend, threads=settings.threads)
        endpoint = p.config.job
        if endpoint in out:
            raise ValueError(f"--models: two {endpoint} models ({name!r} and an earlier one); serve one per job")
        p.warmup()
        out[endpoint] = p
    return out


def _describe(p: Any) -> dict[str, Any]:
    c = p.config
    return {"job": c.job, "architecture": c.architecture.name, "input_shape": list(p.input_shape),
            "backend": p.backend, "classes": list(c.classes) or None}


def _version() -> str:
    from graspkit._version import __version__

    return __version__


def _each(fn: Callable[[Any], Any]) -> Callable[[list[Any]], list[Any]]:
    """A batch function that answers each request on its own: one request's error (returned, not
    raised) leaves the others of its batch answered."""

    def run(batch: list[Any]) -> list[Any]:
        out: list[Any] = []
        for work in batch:
            try:
                out.append(fn(work))
            except Exception as exc:
                out.append(exc)
        return out

    return run


def _runner(endpoint: str, predictor: Any) -> Callable[[list[Any]], list[Any]]:
    """The batch function of one endpoint: its requests' uploads -> JSON answers (or exceptions)."""

    def grasp(work: dict) -> dict:
        # the images are decoded in memory (no file round trip on the hot path); the two small
        # JSON side files go through the CLI's readers
        from graspkit.grasp.predict import decode_rgb, predict_arrays, read_pose
        from graspkit.io.camera_file import read_camera
        from graspkit.io.pointcloud import decode_depth_image

        if work["camera_pose"] and not work["intrinsics"]:
            raise _field_error(ValueError("camera_pose needs intrinsics to lift grasps into 3-D"), "camera_pose")
        cam = T = None
        if work["intrinsics"] or work["camera_pose"]:
            with tempfile.TemporaryDirectory(prefix="graspkit-serve-") as tmp:
                folder = Path(tmp)
                side = {name: _save_upload(folder, name, work[name].encode(), f"{name}.json")
                        for name in ("intrinsics", "camera_pose") if work[name]}
                try:
                    cam = read_camera(side["intrinsics"]) if "intrinsics" in side else None
                    T = read_pose(side["camera_pose"]) if "camera_pose" in side else None
                except Exception as exc:
                    raise _named(exc, {p: n for n, p in side.items()}) from None
        try:
            rgb = decode_rgb(work["rgb"][0], "rgb")
        except Exception as exc:
            raise _field_error(exc, "rgb") from None
        try:
            depth = decode_depth_image(work["depth"][0], "depth", work["depth_scale"], _suffix(work["depth"][1]))
            depth = depth.astype(np.float32)
        except Exception as exc:
            raise _field_error(exc, "depth") from None
        try:
            return predict_arrays(predictor, rgb, depth, cam, T, top_k=work["top_k"])
        except Exception as exc:
            raise _field_error(exc, getattr(exc, "path", None) or "depth") from None

    def material_batch(batch: list[Any]) -> list[Any]:
        # read and check each upload on its own, then one network batch for the good ones
        from graspkit.material.data import read_rgb

        pictures: list[Any] = []
        for work in batch:
            with tempfile.TemporaryDirectory(prefix="graspkit-serve-") as tmp:
                path = _save_upload(Path(tmp), "image", *work["image"])
                try:
                    pic = read_rgb(path)
                    predictor.check_input(pic)
                    pictures.append(pic)
                except Exception as exc:
                    pictures.append(_named(exc, {path: "image"}))
        good = [i for i, p in enumerate(pictures) if not isinstance(p, BaseException)]
        results = predictor.predict_many([pictures[i] for i in good]) if good else []
        out: list[Any] = list(pictures)
        for i, r in zip(good, results):
            out[i] = r.to_dict()
        return out

    def points(work: dict) -> dict:
        with tempfile.TemporaryDirectory(prefix="graspkit-serve-") as tmp:
            path = _save_upload(Path(tmp), "image", *work["image"])
            try:
                image = predictor.transform.read_image(path)
                return predictor.predict(image).to_dict()
            except Exception as exc:
                raise _named(exc, {path: "image"}) from None

    def verify_batch(batch: list[Any]) -> list[Any]:
        # scans and tables are parsed in memory, by the CLI's own parsers
        from graspkit.io.container_scans import iter_table_pairs, parse_scan_file, parse_scan_npz, parse_state_table
        from graspkit.io.textfile import decode_text

        def scan(name: str, data: bytes, filename: str | None):
            # a binary scan (.npz: a zip) or a text scan file, told by the data's first bytes
            if data.startswith(b"PK\x03\x04") or _suffix(filename) == ".npz":
                return parse_scan_npz(data, path=name)
            return parse_scan_file(decode_text(data, name), path=name)  # newlines as the CLI reads them

        pairs: list[Any] = []  # per request: a list of (before, after) or an exception
        for work in batch:
            name = "table"
            try:
                if "table" in work:
                    got = list(iter_table_pairs(parse_state_table(decode_text(work["table"][0], "table"), path="table")))
                    if not got:
                        raise ValueError("the table holds no consecutive pair of states")
                else:
                    name = "before"
                    b = scan(name, *work["before"])
                    name = "after"
                    got = [(b, scan(name, *work["after"]))]
                pairs.append(got)
            except Exception as exc:
                pairs.append(_field_error(exc, name))
        flat = [pr for p in pairs if not isinstance(p, BaseException) for pr in p]
        results = iter(predictor.predict_pairs(flat)) if flat else iter(())  # one network batch for all
        return [p if isinstance(p, BaseException) else {"results": [next(results).to_dict() for _ in p]}
                for p in pairs]

    return {"grasp": _each(grasp), "material": material_batch, "points": _each(points),
            "verify": verify_batch}[endpoint]


def _scene_runner() -> Callable[[list[Any]], list[Any]]:
    """``/v1/scene/plan``: a point cloud (PCD / PLY, or a depth image with intrinsics) -> the pick plan."""

    def plan(work: dict) -> dict:
        from graspkit.io.pointcloud import DEPTH_SUFFIXES, check_depth_scale, read_cloud
        from graspkit.scene.config import load_config
        from graspkit.scene.pipeline import plan_picks
        from graspkit.scene.pose import load_pose

        with tempfile.TemporaryDirectory(prefix="graspkit-serve-") as tmp:
            folder = Path(tmp)
            cloud = _save_upload(folder, "cloud", *work["cloud"])
            side = {name: _save_upload(folder, name, work[name].encode(), f"{name}.json")
                    for name in ("pose", "config", "intrinsics") if work[name]}
            names = {cloud: "cloud", **{p: n for n, p in side.items()}}
            try:
                check_depth_scale(work["depth_scale"])
                if work["depth_scale"] is not None and cloud.suffix not in DEPTH_SUFFIXES:
                    raise ValueError("depth_scale applies to depth images, not to point clouds")
                cfg = load_config(side.get("config"))
                T = load_pose(side["pose"]) if "pose" in side else None
                pc = read_cloud(cloud, side.get("intrinsics"), work["depth_scale"])
                return plan_picks(pc, cfg, T, 0).to_dict()
            except Exception as exc:
                raise _named(exc, names) from None

    return _each(plan)


def _error_response(status: int, message: str, field_name: str | None = None, headers: dict | None = None):
    """Every error answer of the service: ``{"error", "field"}`` JSON (schemas.Error)."""
    from starlette.responses import JSONResponse

    return JSONResponse({"error": message, "field": field_name}, status_code=status, headers=headers)


def _suffix(filename: str | None) -> str | None:
    """An upload's file-name suffix when it is a plain one (``.png``), else None (the data tells)."""
    suffix = Path(filename or "").suffix.lower()
    return suffix if 1 < len(suffix) <= 6 and suffix[1:].isalnum() else None


def _field_error(exc: Exception, field: str) -> Exception:
    """A reader's error about the upload ``field`` as the ValueError the service answers 422 with
    (its message names the line and the field inside the upload). Anything else is a bug and stays
    itself (logged, 500)."""
    if not isinstance(exc, (ValueError, FileNotFoundError)):
        return exc
    err = ValueError(str(exc))
    err.field = field  # type: ignore[attr-defined]
    return err


def _named(exc: Exception, names: dict) -> Exception:
    """A reader's error about a temporary upload file, re-worded to name the request field instead."""
    from graspkit.io.errors import DataFormatError

    if not isinstance(exc, (ValueError, FileNotFoundError)):  # a bug, not bad input: logged, 500
        return exc
    text = str(exc)
    field = None
    for path, name in names.items():
        if path is not None and str(path) in text:
            text, field = text.replace(str(path), name), name
    if field is None and isinstance(exc, DataFormatError) and getattr(exc, "field", None):
        field = exc.field
    return _field_error(ValueError(text), field or next(iter(names.values()), None))
