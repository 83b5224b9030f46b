"""The results store of a batch (``uavtb regress`` / ``uavtb sweep``): one SQLite file (stdlib ``sqlite3``), one row
per finished run, committed as each run finishes, so that a batch killed at any point (``kill -9``) is completed by
``--resume`` with no run lost or flown twice (docs/batch.md, "Results store").

Tables: ``meta`` (key, value: the batch kind, name and content hash, so that a store is resumed only by the batch that
started it) and ``results`` (``task_id`` primary key: a second row for one run is refused by SQLite itself;
``position``: the run's place in the batch; ``status`` ``ok`` or ``error``; ``result_json``: what the worker
returned; ``error``: the traceback of a run that raised; ``wall_s``; ``finished_at`` UTC).
"""

from __future__ import annotations

import datetime
import json
import sqlite3
from dataclasses import dataclass
from pathlib import Path

from detector.errors import UavtbError

STORE_NAME = "results.sqlite"
_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS results (
    task_id TEXT PRIMARY KEY,
    position INTEGER NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'error')),
    result_json TEXT,
    error TEXT NOT NULL DEFAULT '',
    wall_s REAL NOT NULL,
    finished_at TEXT NOT NULL
);
"""


class StoreError(UavtbError, ValueError):
    """A results store that cannot be used as asked (an earlier batch's results without --resume, another batch's
    store, an unreadable file): names the file, what was expected and what was found."""


@dataclass(frozen=True)
class TaskResult:
    """One finished run: ``status`` "ok" with ``result`` (the worker's JSON dict) or "error" with ``error`` (the
    traceback); ``wall_s`` seconds in the worker."""

    task_id: str
    position: int
    status: str
    result: dict | None
    error: str
    wall_s: float


class ResultStore:
    """The store at ``path`` for the batch ``kind`` / ``name`` / ``content_hash``. A new store is created; an
    existing one with results is reused only with ``resume`` and only by the same batch (``StoreError``
    otherwise: nothing already computed is overwritten)."""

    def __init__(self, path: Path, *, kind: str, name: str, content_hash: str, resume: bool):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._db = sqlite3.connect(self.path, isolation_level=None)  # autocommit; explicit transactions below
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")  # a committed row survives kill -9 and power loss
            self._db.executescript(_SCHEMA)
            meta = dict(self._db.execute("SELECT key, value FROM meta"))
            n = self._db.execute("SELECT COUNT(*) FROM results").fetchone()[0]
        except sqlite3.DatabaseError as e:
            raise StoreError(f"{self.path}: expected a uavtb results store (SQLite), found an unreadable file "
                             f"({e})") from None
        want = {"kind": kind, "name": name, "content_hash": content_hash}
        if n and not resume:
            raise StoreError(f"{self.path}: expected an empty results store, found {n} results of an earlier "
                             f"{meta.get('kind', 'batch')} {meta.get('name', '?')!r}; pass --resume to complete "
                             f"it, or choose another --report folder")
        if meta and meta != want:
            diff = ", ".join(f"{k} {meta.get(k)!r}" for k in want if meta.get(k) != want[k])
            raise StoreError(f"{self.path}: expected the results of {kind} {name!r} (content {content_hash}), "
                             f"found those of another batch ({diff}); choose another --report folder")
        if not meta:
            with self._db:
                self._db.executemany("INSERT INTO meta VALUES (?, ?)", want.items())

    def done_ids(self) -> set[str]:
        return {r[0] for r in self._db.execute("SELECT task_id FROM results")}

    def add(self, r: TaskResult) -> None:
        """Commit one finished run (a second row for one ``task_id`` raises ``sqlite3.IntegrityError``)."""
        now = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        self._db.execute("BEGIN IMMEDIATE")
        try:
            self._db.execute("INSERT INTO results VALUES (?, ?, ?, ?, ?, ?, ?)",
                             (r.task_id, r.position, r.status, None if r.result is None else json.dumps(r.result),
                              r.error, r.wall_s, now))
            self._db.execute("COMMIT")
        except BaseException:
            self._db.execute("ROLLBACK")
            raise

    def results(self) -> list[TaskResult]:
        """Every stored run, in batch order."""
        rows = self._db.execute("SELECT task_id, position, status, result_json, error, wall_s FROM results "
                                "ORDER BY position")
        return [TaskResult(t, p, s, None if j is None else json.loads(j), e, w) for t, p, s, j, e, w in rows]

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
