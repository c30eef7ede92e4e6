"""``graspkit label serve``: the labelling service (FastAPI) and the queue behind it.

The page (``static/``: plain HTML, JS and CSS shipped in the package, nothing from a CDN) asks for
the next item, shows its pictures and the model's guess, and posts each label as the annotator
makes it; the answer comes after the label is committed to the database (:mod:`.store`), and
carries the next item so that the page moves on at once. Items are addressed by their database id:
no request names a file, so none can reach outside DATA.

Endpoints (all JSON but the page and the pictures)::

    GET  /                               the page
    GET  /static/{app.js,app.css}
    GET  /api/task                       kind, classes, annotator, model, order, keys
    GET  /api/next                       the next item of the queue (null when all are done) + progress
    GET  /api/items/{id}                 one item: pictures, current label, starting label, guess
    GET  /api/items/{id}/pictures/{name} PNG
    GET  /api/items/{id}/history         its events (who, when, what)
    POST /api/items/{id}                 {"action": "label", "value": {...}} or {"action": "skip"}
    POST /api/undo                       take back this annotator's latest label or skip
    GET  /api/progress

Bad requests get ``4xx {"error": "...", "field": "..."}``, never a traceback page.
"""


import getpass
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from graspkit.label.store import ItemState, Store
from graspkit.label.tasks import ORDERS, LabelError, Task, open_task

log = logging.getLogger(__name__)

STATIC = ("index.html", "app.js", "app.css")
#: pictures the page preloads ahead of the one shown
LOOKAHEAD = 2


@dataclass
class LabelSettings:
    data: Path
    db: Path
    annotator: str | None = None   # default: the login name
    model: str | None = "default"  # a model name or bundle folder; "default" = the task's shipped one; None = none
    order: str | None = None       # default: uncertainty with a model, data order without
    device: str = "cpu"
    max_body_kb: float = 1024.0
    classes: list[str] | None = None         # grasp points on a folder of images without labels.json
    centre_classes: list[str] | None = None  # ... and the types that get a centre of gravity

    def __post_init__(self) -> None:
        if self.order is not None and self.order not in ORDERS:
            raise ValueError(f"--order: expected one of {', '.join(ORDERS)}, got {self.order!r}")
        if not 0 < self.max_body_kb <= 65536:
            raise ValueError(f"--max-body-kb: expected a number in (0, 65536], got {self.max_body_kb}")
        name = self.annotator if self.annotator is not None else getpass.getuser()
        if not name.strip() or len(name) > 64 or any(c in name for c in "\r\n\t"):
            raise ValueError(f"--annotator: expected a name of 1 to 64 characters on one line, got {name!r}")
        self.annotator = name.strip()


class Labeller:
    """The queue, the labels and the model's guesses of one ``label serve`` run (no HTTP here)."""

    def __init__(self, settings: LabelSettings, predictor: Any = None) -> None:
        self.settings = settings
        self.store = Store(settings.db)
        try:
            saved = self.store.options()
            for name in ("classes", "centre_classes"):
                given = getattr(settings, name)
                if given and saved.get(name) is not None and list(given) != saved[name]:
                    raise ValueError(f"--{name.replace('_', '-')}: this database labels {saved[name]}, not {list(given)}")
            self.task: Task = open_task(settings.data, settings.classes or saved.get("classes"),
                                        settings.centre_classes or saved.get("centre_classes"))
            options = {"source": getattr(self.task, "source", self.task.kind)}
            if self.task.kind == "points" and not (self.task.root / "labels.json").is_file():  # a cell's own images
                options.update(classes=self.task.dataset.classes, centre_classes=self.task.dataset.centre_classes)
            self.store.bind(self.task.root, self.task.kind, options)
            keys = self.task.keys()
            if not keys:
                raise ValueError(f"DATA: {settings.data} holds no {self.task.kind} to label")
            self.ids = self.store.sync_items(keys)
            self.keys = {i: k for k, i in self.ids.items()}
            self.model = self._model_name(predictor)
            self.order = settings.order or ("uncertainty" if self.model else "data")
            if self.order != "data" and not self.model:
                raise ValueError(f"--order {self.order} needs a model (--model), which guesses for the order")
            self._guess(predictor)
            self.session = self.store.start_session(settings.annotator or "")
            self.started = time.time()
        except BaseException:
            self.store.close()
            raise

    # ---- the model's guesses --------------------------------------------------------------------

    def _model_name(self, predictor: Any) -> str | None:
        if predictor is not None:
            return str(getattr(predictor, "path", None) or "given")
        m = self.settings.model
        if m == "default":
            m = self.task.default_model
            if m is None:
                log.warning("no shipped model fits this data; the queue is in data order, without guesses")
        return m

    def _guess(self, predictor: Any) -> None:
        """The model's guess and priority of every item, from the database when this model and order
        made them before (a restart does not run the model again)."""
        if not self.model:
            return
        tag = f"{self.model}|{self.order}"
        cached = self.store.cached_guesses(tag)
        missing = [k for k, i in self.ids.items() if i not in cached]
        if not missing:
            return
        if predictor is None:
            from graspkit.models.registry import load

            predictor = load(self.model, device=self.settings.device)
        why = self.task.model_fits(predictor)
        if why is not None:
            raise ValueError(f"--model {self.model}: {why}")
        got = self.task.guesses(predictor, missing, self.order)
        self.store.set_guesses(tag, {self.ids[k]: v for k, v in got.items()})

    # ---- the queue ------------------------------------------------------------------------------

    def _items(self) -> list[ItemState]:
        return [it for it in self.store.items() if it.id in self.keys]

    def queue(self, items: list[ItemState] | None = None) -> list[ItemState]:
        """Open items in queue order, then skipped ones in the same order; labelled ones are done."""
        items = self._items() if items is None else items
        if self.order == "data":
            rank = sorted(items, key=lambda it: it.position)
        else:
            rank = sorted(items, key=lambda it: (it.priority is None, it.priority or 0.0, it.position))
        return [it for it in rank if it.state == "open"] + [it for it in rank if it.state == "skipped"]

    def progress(self, items: list[ItemState] | None = None) -> dict[str, Any]:
        items = self._items() if items is None else items
        counts = {s: sum(it.state == s for it in items) for s in ("open", "labelled", "skipped")}
        return {"total": len(items), **counts, **self.store.rate(self.session)}

    def item(self, item_id: int, items: list[ItemState] | None = None) -> dict[str, Any]:
        if item_id not in self.keys:
            raise KeyError(item_id)
        items = self._items() if items is None else items
        it = next(i for i in items if i.id == item_id)
        key = it.key
        start, source = None, None
        if it.state == "labelled":
            start, source = it.value, "label"
        else:
            file = self.task.start(key)
            if file is not None:
                start, source = file, "file"
            elif it.guess and (it.guess.get("rects") or it.guess.get("points")):
                start, source = {k: v for k, v in it.guess.items() if k in ("rects", "points")}, "model"
        queue = self.queue(items)
        ids = [q.id for q in queue]
        after = ids[ids.index(item_id) + 1:] if item_id in ids else ids
        return {"id": it.id, "position": it.position, "state": it.state, "value": it.value, "start": start,
                "start_from": source, "guess": it.guess, "info": self.task.info(key),
                "pictures": {n: f"/api/items/{it.id}/pictures/{n}" for n in self.task.picture_names()},
                "upcoming": [{"id": i, "pictures": {n: f"/api/items/{i}/pictures/{n}" for n in self.task.picture_names()}}
                             for i in after[:LOOKAHEAD]]}

    def next(self) -> dict[str, Any]:
        items = self._items()
        queue = self.queue(items)
        return {"item": self.item(queue[0].id, items) if queue else None, "progress": self.progress(items)}

    def save(self, item_id: int, body: Any) -> dict[str, Any]:
        """Commit one label or skip (checked first); the answer holds the next item."""
        if item_id not in self.keys:
            raise KeyError(item_id)
        if not isinstance(body, dict):
            raise LabelError("body", "expected a JSON object {\"action\": ..., \"value\": ...}")
        unknown = sorted(set(body) - {"action", "value"})
        if unknown:
            raise LabelError(unknown[0], "unknown field (expected action, value)")
        action = body.get("action")
        if action not in ("label", "skip"):
            raise LabelError("action", f"expected label or skip, got {action!r}")
        value = self.task.check(self.keys[item_id], body.get("value")) if action == "label" else None
        event = self.store.record(item_id, self.session, action, value)
        return {"saved": event, **self.next()}

    def undo(self) -> dict[str, Any]:
        item_id = self.store.undo(self.session)
        if item_id is None:
            return {"undone": None, **self.next()}
        items = self._items()
        return {"undone": item_id, "item": self.item(item_id, items), "progress": self.progress(items)}

    def describe(self) -> dict[str, Any]:
        return {**self.task.describe(), "annotator": self.settings.annotator, "model": self.model,
                "order": self.order, "data": self.task.root.name}

    def close(self) -> None:
        self.store.close()


def create_app(labeller: Labeller, host: str = "127.0.0.1"):
    """The ASGI app around one :class:`Labeller`."""
    from fastapi import FastAPI, Request
    from fastapi.responses import JSONResponse, Response
    from starlette.exceptions import HTTPException as StarletteHTTPException

    from graspkit.io.errors import DataFormatError

    limit = int(labeller.settings.max_body_kb * 1024)
    app = FastAPI(title="graspkit label", docs_url=None, redoc_url=None, openapi_url=None)
    allowed_hosts = {"127.0.0.1", "localhost", "[::1]", host}

    def error(status: int, message: str, field: str | None = None) -> JSONResponse:
        return JSONResponse({"error": message, "field": field}, status_code=status)

    @app.middleware("http")
    async def guard(request: Request, call_next):
        # a page of another site cannot reach this one through DNS rebinding (the Host must be ours)
        # nor post to it with a plain form (labels are JSON, which a form cannot send)
        hostname = request.headers.get("host", "").rsplit(":", 1)[0] if request.headers.get("host") else ""
        if host not in ("0.0.0.0", "::") and hostname not in allowed_hosts:
            return error(400, f"unexpected Host header {request.headers.get('host')!r}", "host")
        length = request.headers.get("content-length")
        if length is not None and (not length.isdigit() or int(length) > limit):
            return error(413, f"the request body may hold at most {limit} bytes", "content-length")
        if request.method == "POST" and request.headers.get("content-type", "").split(";")[0].strip() != "application/json":
            return error(415, "expected Content-Type: application/json", "content-type")
        try:
            response = await call_next(request)
        except Exception:  # a bug: logged with its traceback, a plain JSON 500 for the page
            log.exception("serving %s", request.url.path)
            return error(500, "internal error (logged by the server)")
        response.headers["Content-Security-Policy"] = "default-src 'self'; img-src 'self'; style-src 'self'"
        response.headers["X-Content-Type-Options"] = "nosniff"
        # an item's pictures never change while DATA does not (the page preloads them); the rest may
        response.headers["Cache-Control"] = "private, max-age=3600" if "/pictures/" in request.url.path else "no-cache"
        return response

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request, exc: StarletteHTTPException):  # unknown path, wrong method
        return error(exc.status_code, str(exc.detail), "path" if exc.status_code == 404 else None)

    from fastapi.exceptions import RequestValidationError

    @app.exception_handler(RequestValidationError)
    async def bad_request(request, exc: RequestValidationError):
        first = exc.errors()[0] if exc.errors() else {}
        where = ".".join(str(p) for p in first.get("loc", ()) if p not in ("path", "query", "body"))
        return error(422, first.get("msg", "invalid request"), where or None)

    async def body_json(request: Request) -> Any:
        data = b""
        async for chunk in request.stream():  # a body without Content-Length is limited as it arrives
            data += chunk
            if len(data) > limit:
                raise LabelError("body", f"the request body may hold at most {limit} bytes")
        try:
            return json.loads(data)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise LabelError("body", f"not JSON ({exc})") from None

    def call(fn, *args) -> Any:
        try:
            return fn(*args)
        except LabelError as exc:
            return error(422, exc.message, exc.field)
        except KeyError:
            return error(404, "no such item", "id")
        except (DataFormatError, OSError) as exc:  # the data's own files: the message names the file
            return error(422, f"cannot read this item: {exc}", "item")

    def static(name: str) -> Response:
        from importlib.resources import files

        media = {"html": "text/html", "js": "text/javascript", "css": "text/css"}[name.rsplit(".", 1)[1]]
        text = (files("graspkit.label") / "static" / name).read_bytes()
        return Response(text, media_type=f"{media}; charset=utf-8")

    @app.get("/")
    def index():
        return static("index.html")

    @app.get("/favicon.ico")
    def favicon():  # the browser asks for one; there is none
        return Response(status_code=204)

    @app.get("/static/{name}")
    def static_file(name: str):
        if name not in STATIC:
            return error(404, f"no such file (the page has {', '.join(STATIC)})", "name")
        return static(name)

    @app.get("/api/task")
    def task():
        return labeller.describe()

    @app.get("/api/next")
    def next_item():
        return call(labeller.next)

    @app.get("/api/progress")
    def progress():
        return labeller.progress()

    @app.get("/api/items/{item_id}")
    def item(item_id: int):
        return call(labeller.item, item_id)

    @app.get("/api/items/{item_id}/pictures/{name}")
    def picture(item_id: int, name: str):
        if item_id not in labeller.keys:
            return error(404, "no such item", "id")
        got = call(labeller.task.picture, labeller.keys[item_id], name)
        return got if isinstance(got, JSONResponse) else Response(got, media_type="image/png")

    @app.get("/api/items/{item_id}/history")
    def history(item_id: int):
        if item_id not in labeller.keys:
            return error(404, "no such item", "id")
        return {"events": labeller.store.history(item_id)}

    @app.post("/api/items/{item_id}")
    async def save(item_id: int, request: Request):
        try:
            body = await body_json(request)
        except LabelError as exc:
            return error(413 if "at most" in exc.message else 400, exc.message, exc.field)
        import anyio

        return await anyio.to_thread.run_sync(call, labeller.save, item_id, body)

    @app.post("/api/undo")
    def undo():
        return call(labeller.undo)

    return app
