"""The label store: one SQLite file holding the items of a DATA folder, who labelled what, and every
label, skip and undo as an append-only event.

Durability: the database runs in WAL mode with ``synchronous=FULL`` and every label is its own
transaction, committed before the server answers the browser. WAL alone (``synchronous=NORMAL``)
already survives a ``kill -9`` of the server (the WAL is in the operating system's page cache), but
after a power cut or an OS crash the last transactions could be rolled back; ``FULL`` fsyncs the WAL
at every commit, so a label the browser was told is saved survives that too. The cost is one fsync
per label (milliseconds), against one label a second at most from a person.

Tables::

    meta(key, value)                 schema version, DATA folder, task kind
    items(id, key, position, priority, guess, model)
                                     one per thing to label; ``key`` names it inside DATA (the
                                     client only ever sees ``id``); the model's guess (JSON) and
                                     the queue priority are cached per model
    sessions(id, annotator, started) one per ``label serve`` run
    events(id, item_id, session_id, t, action, value, prev_event, undoes, effective)
                                     append-only (triggers refuse UPDATE and DELETE)

An event's ``value`` is the item's label after it (JSON; ``NULL`` when the item is open again or
skipped). ``action`` is ``label``, ``skip`` or ``undo``. ``effective`` (undo events only) is the label/skip
event whose state the item is back in, or ``NULL`` when it is open again. An item's state is its latest event's.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

SCHEMA_VERSION = 1

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS items (
    id INTEGER PRIMARY KEY, key TEXT NOT NULL UNIQUE, position INTEGER NOT NULL,
    priority REAL, guess TEXT, model TEXT);
CREATE TABLE IF NOT EXISTS sessions (id INTEGER PRIMARY KEY, annotator TEXT NOT NULL, started REAL NOT NULL);
CREATE TABLE IF NOT EXISTS events (
    id INTEGER PRIMARY KEY, item_id INTEGER NOT NULL REFERENCES items(id),
    session_id INTEGER NOT NULL REFERENCES sessions(id), t REAL NOT NULL,
    action TEXT NOT NULL CHECK (action IN ('label', 'skip', 'undo')), value TEXT,
    prev_event INTEGER REFERENCES events(id), undoes INTEGER REFERENCES events(id),
    effective INTEGER REFERENCES events(id));
CREATE INDEX IF NOT EXISTS events_item ON events (item_id, id);
CREATE TRIGGER IF NOT EXISTS events_no_update BEFORE UPDATE ON events
    BEGIN SELECT RAISE(ABORT, 'the event log is append-only'); END;
CREATE TRIGGER IF NOT EXISTS events_no_delete BEFORE DELETE ON events
    BEGIN SELECT RAISE(ABORT, 'the event log is append-only'); END;
"""

#: the latest event of every item that has one
_LATEST = "SELECT e.* FROM events e JOIN (SELECT item_id, max(id) AS id FROM events GROUP BY item_id) m ON e.id = m.id"


class StoreError(ValueError):
    """A database that does not fit the request (another DATA folder, another task kind, ...)."""


@dataclass(frozen=True)
class ItemState:
    """One item as the queue sees it: ``state`` is ``open``, ``labelled`` or ``skipped``."""

    id: int
    key: str
    position: int
    state: str
    value: Any
    priority: float | None
    guess: Any


class Store:
    """A label database. Thread-safe (one connection behind a lock; FastAPI runs handlers in threads)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.exists() and not self.path.is_file():
            raise StoreError(f"--db: {self.path} is not a file")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        try:
            self._db = sqlite3.connect(self.path, isolation_level=None, check_same_thread=False, timeout=10)
            self._db.row_factory = sqlite3.Row
            mode = self._db.execute("PRAGMA journal_mode=WAL").fetchone()[0]
            if mode.lower() != "wal":
                raise StoreError(f"--db: {self.path}: SQLite refused WAL mode (got {mode}); use a local disk")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.execute("PRAGMA foreign_keys=ON")
            with self._tx():
                for statement in _statements(_SCHEMA):  # executescript would commit on its own
                    self._db.execute(statement)
                version = self._meta("schema_version")
                if version is None:
                    self._set_meta("schema_version", str(SCHEMA_VERSION))
                elif int(version) > SCHEMA_VERSION:
                    raise StoreError(f"--db: {self.path} was written by a newer graspkit (schema {version})")
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"--db: {self.path}: not a label database ({exc})") from None

    # ---- plumbing -------------------------------------------------------------------------------

    @contextmanager
    def _tx(self) -> Iterator[None]:
        """One transaction; committed (and, with synchronous=FULL, on disk) when the block ends."""
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")

    def _meta(self, key: str) -> str | None:
        row = self._db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return None if row is None else row[0]

    def _set_meta(self, key: str, value: str) -> None:
        self._db.execute("INSERT INTO meta (key, value) VALUES (?, ?) ON CONFLICT(key) DO UPDATE SET value = excluded.value",
                         (key, value))

    def close(self) -> None:
        with self._lock:
            self._db.close()

    def meta(self, key: str) -> str | None:
        with self._lock:
            return self._meta(key)

    # ---- set-up ---------------------------------------------------------------------------------

    def bind(self, data: Path, kind: str, options: dict[str, Any] | None = None) -> None:
        """Tie the database to one DATA folder and task kind (refusing another pair later)."""
        with self._lock, self._tx():
            root, have = self._meta("data"), self._meta("kind")
            if root is None:
                self._set_meta("data", str(data))
                self._set_meta("kind", kind)
                self._set_meta("options", json.dumps(options or {}, sort_keys=True))
                return
            if Path(root) != data:
                raise StoreError(f"--db: this database labels {root}, not {data} (one database per DATA folder)")
            if have != kind:
                raise StoreError(f"--db: this database holds {have} labels, but {data} is a {kind} folder")

    def options(self) -> dict[str, Any]:
        return json.loads(self.meta("options") or "{}")

    def sync_items(self, keys: Sequence[str]) -> dict[str, int]:
        """Make sure every key has an item (in the order given); returns key -> id."""
        with self._lock, self._tx():
            have = {r["key"]: r["id"] for r in self._db.execute("SELECT id, key FROM items")}
            for pos, key in enumerate(keys):
                if key in have:
                    self._db.execute("UPDATE items SET position = ? WHERE id = ?", (pos, have[key]))
                else:
                    have[key] = self._db.execute("INSERT INTO items (key, position) VALUES (?, ?)", (key, pos)).lastrowid
            return {k: have[k] for k in keys}

    def cached_guesses(self, model: str) -> dict[int, tuple[float | None, Any]]:
        """Item id -> (priority, guess) that ``model`` gave before (so a restart need not run it again)."""
        with self._lock:
            rows = self._db.execute("SELECT id, priority, guess FROM items WHERE model = ?", (model,)).fetchall()
        return {r["id"]: (r["priority"], json.loads(r["guess"]) if r["guess"] else None) for r in rows}

    def set_guesses(self, model: str, guesses: dict[int, tuple[float | None, Any]]) -> None:
        with self._lock, self._tx():
            for item_id, (priority, guess) in guesses.items():
                self._db.execute("UPDATE items SET priority = ?, guess = ?, model = ? WHERE id = ?",
                                 (priority, json.dumps(guess, allow_nan=False), model, item_id))

    def start_session(self, annotator: str) -> int:
        with self._lock, self._tx():
            return self._db.execute("INSERT INTO sessions (annotator, started) VALUES (?, ?)",
                                    (annotator, time.time())).lastrowid

    # ---- labels ---------------------------------------------------------------------------------

    def _latest(self, item_id: int) -> sqlite3.Row | None:
        return self._db.execute("SELECT * FROM events WHERE item_id = ? ORDER BY id DESC LIMIT 1", (item_id,)).fetchone()

    def record(self, item_id: int, session_id: int, action: str, value: Any = None) -> int:
        """Append a ``label`` (with its value) or ``skip`` event; committed when this returns."""
        if action not in ("label", "skip"):
            raise ValueError(f"action: expected label or skip, got {action!r}")
        text = json.dumps(value, allow_nan=False, sort_keys=True) if action == "label" else None
        with self._lock, self._tx():
            if self._db.execute("SELECT 1 FROM items WHERE id = ?", (item_id,)).fetchone() is None:
                raise KeyError(item_id)
            prev = self._latest(item_id)
            cur = self._db.execute(
                "INSERT INTO events (item_id, session_id, t, action, value, prev_event) VALUES (?, ?, ?, ?, ?, ?)",
                (item_id, session_id, time.time(), action, text, prev["id"] if prev else None))
            return cur.lastrowid

    def undo(self, session_id: int) -> int | None:
        """Undo this annotator's latest label or skip that is still in force; returns its item id
        (``None`` when there is nothing to undo). The undo is itself an event."""
        with self._lock, self._tx():
            annotator = self._db.execute("SELECT annotator FROM sessions WHERE id = ?", (session_id,)).fetchone()[0]
            rows = self._db.execute(
                "SELECT e.* FROM events e JOIN sessions s ON s.id = e.session_id WHERE s.annotator = ? "
                "AND e.action IN ('label', 'skip') AND e.id NOT IN (SELECT undoes FROM events WHERE undoes IS NOT NULL) "
                "ORDER BY e.id DESC", (annotator,)).fetchall()
            for e in rows:
                if self._in_force(e["item_id"]) != e["id"]:
                    continue  # changed since by someone else: not this annotator's to take back
                before = self._db.execute("SELECT * FROM events WHERE id = ?", (e["prev_event"],)).fetchone() \
                    if e["prev_event"] is not None else None
                back = self._state_event(before)
                value = back["value"] if back is not None else None
                action_state = back["id"] if back is not None else None
                self._db.execute(
                    "INSERT INTO events (item_id, session_id, t, action, value, prev_event, undoes, effective) "
                    "VALUES (?, ?, ?, 'undo', ?, ?, ?, ?)",
                    (e["item_id"], session_id, time.time(), value, self._latest(e["item_id"])["id"], e["id"],
                     action_state))
                return e["item_id"]
            return None

    def _state_event(self, event: sqlite3.Row | None) -> sqlite3.Row | None:
        """The label/skip event whose state ``event`` leaves its item in (``None``: open)."""
        if event is None:
            return None
        if event["action"] != "undo":
            return event
        if event["effective"] is None:
            return None
        return self._db.execute("SELECT * FROM events WHERE id = ?", (event["effective"],)).fetchone()

    def _in_force(self, item_id: int) -> int | None:
        latest = self._latest(item_id)
        state = self._state_event(latest)
        return None if state is None else state["id"]

    # ---- reading --------------------------------------------------------------------------------

    def items(self) -> list[ItemState]:
        """Every item with its state, in DATA order."""
        with self._lock:
            rows = self._db.execute(
                f"SELECT i.id, i.key, i.position, i.priority, i.guess, l.action, l.value, l.effective, "
                f"(SELECT action FROM events WHERE id = l.effective) AS eff_action "
                f"FROM items i LEFT JOIN ({_LATEST}) l ON l.item_id = i.id ORDER BY i.position").fetchall()
        return [self._item(r) for r in rows]

    @staticmethod
    def _item(r: sqlite3.Row) -> ItemState:
        action = r["action"] if r["action"] != "undo" else r["eff_action"]
        state = {"label": "labelled", "skip": "skipped"}.get(action, "open")
        value = json.loads(r["value"]) if state == "labelled" and r["value"] is not None else None
        return ItemState(r["id"], r["key"], r["position"], state, value, r["priority"],
                         json.loads(r["guess"]) if r["guess"] else None)

    def item(self, item_id: int) -> ItemState:
        for it in self.items():
            if it.id == item_id:
                return it
        raise KeyError(item_id)

    def labels(self) -> dict[str, Any]:
        """Item key -> its label value, for every labelled item (what an export writes)."""
        return {it.key: it.value for it in self.items() if it.state == "labelled"}

    def history(self, item_id: int | None = None) -> list[dict[str, Any]]:
        """The event log (of one item, or all), oldest first, with the annotator of each event."""
        where, args = ("WHERE e.item_id = ?", (item_id,)) if item_id is not None else ("", ())
        with self._lock:
            rows = self._db.execute(
                f"SELECT e.id, e.item_id, i.key, s.annotator, e.session_id, e.t, e.action, e.value, e.undoes "
                f"FROM events e JOIN sessions s ON s.id = e.session_id JOIN items i ON i.id = e.item_id {where} "
                f"ORDER BY e.id", args).fetchall()
        return [{"event": r["id"], "item": r["item_id"], "key": r["key"], "annotator": r["annotator"],
                 "session": r["session_id"], "t": r["t"], "action": r["action"],
                 "value": json.loads(r["value"]) if r["value"] is not None else None, "undoes": r["undoes"]}
                for r in rows]

    def rate(self, session_id: int) -> dict[str, Any]:
        """Labels made in this session and the rate (labels per hour from its first to its latest label)."""
        with self._lock:
            row = self._db.execute("SELECT count(*), min(t), max(t) FROM events WHERE session_id = ? AND action = 'label'",
                                   (session_id,)).fetchone()
        n, t0, t1 = row[0], row[1], row[2]
        per_hour = n / (t1 - t0) * 3600.0 if n >= 2 and t1 > t0 else None
        return {"session_labels": n, "labels_per_hour": per_hour}


def _statements(script: str) -> list[str]:
    """The statements of a schema script (triggers hold ';' inside BEGIN ... END)."""
    out, buf = [], []
    for line in script.strip().splitlines():
        buf.append(line)
        text = "\n".join(buf).strip()
        if text.endswith(";") and (not text.upper().startswith("CREATE TRIGGER") or text.upper().endswith("END;")):
            out.append(text)
            buf = []
    return out
