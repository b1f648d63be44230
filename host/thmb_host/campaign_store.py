"""A campaign directory's durable results: Parquet chunks written as tasks finish, read back to resume.

    DIR/campaign.json               the campaign's full configuration (format, seed, sweep, base scenario, tasks)
    DIR/chunks/chunk-NNNNNN.parquet  finished tasks, one row each: task, kind, name, group, error, result, wall_s,
                                     worker; the configuration JSON and the seed in the file's schema metadata
    DIR/.lock                        held (flock) by the one driver writing the directory

Each chunk is written to a temporary name, fsync()ed and renamed into place, so a driver killed at any point
(SIGKILL included) leaves only whole chunks behind: what a chunk holds is finished and is never run again, what
was not yet in a chunk is run again by ``campaign --resume DIR``. Every chunk carries the configuration; reading a
directory checks that every chunk belongs to the campaign of campaign.json and that no task is in two chunks
with different results (a task can never be stored twice: the single writer records each index once).

``result`` is the task's result as JSON text (exact: Python writes floats with repr), the other columns are for
querying with pyarrow or pandas without parsing it.

Reading back never holds the whole campaign: :meth:`Store.index` reads only the ``task`` column of each chunk (a
bitmap of the stored tasks, 1 byte per task), and :meth:`Store.rows` yields the rows in task order a window of
tasks at a time, reading only the chunks whose task range overlaps the window (chunks are written about in task
order, so a window touches a few of them).
"""
from __future__ import annotations

import fcntl
import json
import os
from dataclasses import dataclass
from pathlib import Path

FORMAT = "thmb-campaign/1"
META_KEY = b"thmb.campaign"


class StoreError(RuntimeError):
    """The directory does not hold (this) campaign, or another driver is writing it."""


def _schema():
    import pyarrow as pa

    return pa.schema([("task", pa.int64()), ("kind", pa.string()), ("name", pa.string()), ("group", pa.string()),
                      ("error", pa.string()), ("result", pa.string()), ("wall_s", pa.float64()),
                      ("worker", pa.string())])


def _atomic_write(path: Path, write) -> None:
    tmp = path.with_name(f".tmp-{os.getpid()}-{path.name}")
    write(tmp)
    fd = os.open(tmp, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, path)
    dfd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)


def config_text(config: dict) -> str:
    return json.dumps(config, sort_keys=True, separators=(",", ":"))


class Store:
    #: tasks read back per window by :meth:`rows` (the driver holds at most one window of results)
    WINDOW = 1024

    def __init__(self, directory):
        self.dir = Path(directory)
        self.chunks = self.dir / "chunks"
        self._lock_fd = None
        self._seq = None
        self.config = None
        self._cfg_text = None

    # ------------------------------------------------------------------------------------------------ lifecycle
    def lock(self) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.dir / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise StoreError(f"{self.dir}: another campaign driver is writing this directory") from None
        self._lock_fd = fd

    def unlock(self) -> None:
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    def exists(self) -> bool:
        return (self.dir / "campaign.json").is_file()

    def create(self, config: dict) -> None:
        """A fresh campaign in the directory (any earlier chunks are removed)."""
        self.chunks.mkdir(parents=True, exist_ok=True)
        for p in self.chunks.iterdir():
            if p.suffix == ".parquet":
                p.unlink()
        self.config = json.loads(json.dumps(dict(config, format=FORMAT)))
        self._cfg_text = config_text(self.config)
        _atomic_write(self.dir / "campaign.json",
                      lambda p: p.write_text(json.dumps(self.config, indent=2, sort_keys=True) + "\n"))
        self._seq = 0

    def open(self) -> dict:
        """The stored configuration (to resume)."""
        p = self.dir / "campaign.json"
        if not p.is_file():
            raise StoreError(f"{self.dir}: no campaign.json (not a campaign directory)")
        cfg = json.loads(p.read_text())
        if cfg.get("format") != FORMAT:
            raise StoreError(f"{p}: format {cfg.get('format')!r}, expected {FORMAT!r}")
        self.config = cfg
        self._cfg_text = config_text(cfg)
        self.chunks.mkdir(parents=True, exist_ok=True)
        for p in self.chunks.glob(".tmp-*"):        # a chunk the killed driver did not finish writing
            p.unlink()
        return cfg

    # ------------------------------------------------------------------------------------------------ chunks
    def _chunk_files(self) -> list[Path]:
        return sorted(self.chunks.glob("chunk-*.parquet"))

    def _read(self, f: Path, columns: list[str]):
        """The columns of one chunk, after checking that it belongs to this campaign."""
        import pyarrow.parquet as pq

        t = pq.read_table(f, columns=columns)
        meta = (t.schema.metadata or {}).get(META_KEY)
        if meta is None or json.loads(meta) != self.config:
            raise StoreError(f"{f}: belongs to another campaign (its configuration differs from campaign.json)")
        return t

    def index(self, n_tasks: int | None = None) -> "Index":
        """Which tasks are stored (reads the ``task`` column of every chunk only). A task stored in two chunks
        must have the same result in both (else StoreError); the first chunk's row is the one used."""
        import numpy as np

        n = int(self.config.get("tasks", 0) if n_tasks is None else n_tasks)
        done = np.zeros(n, dtype=bool)
        spans, dup_tasks = [], []
        files = self._chunk_files()
        for f in files:
            tasks = self._read(f, ["task"]).column("task").to_numpy()
            if tasks.size == 0:
                continue
            if tasks.min() < 0 or tasks.max() >= n:
                raise StoreError(f"{f}: task index outside 0..{n - 1}")
            order = np.sort(tasks)
            dup_tasks += order[1:][order[1:] == order[:-1]].tolist()       # twice in this chunk
            seen = done[tasks]
            if seen.any():                                                  # ... or in an earlier one
                dup_tasks += tasks[seen].tolist()
            done[tasks] = True
            spans.append((f, int(order[0]), int(order[-1])))
        if dup_tasks:
            self._check_duplicates(spans, set(dup_tasks))
        if files:
            self._seq = max(int(f.stem.split("-")[1]) for f in files) + 1
        elif self._seq is None:
            self._seq = 0
        return Index(done, spans, len(dup_tasks))  # duplicates: the rows beyond the first of a task

    def _check_duplicates(self, spans, dups: set) -> None:
        first: dict = {}
        for f, lo, hi in spans:
            if not any(lo <= d <= hi for d in dups):
                continue
            for r in self._read(f, ["task", "result", "error"]).to_pylist():
                if r["task"] not in dups:
                    continue
                old = first.setdefault(r["task"], r)
                if old is not r and (old["result"] != r["result"] or old["error"] != r["error"]):
                    raise StoreError(f"{f}: task {r['task']} stored twice with different results")

    def rows(self, index: "Index", columns=("task", "result"), start: int = 0, stop: int | None = None,
             window: int | None = None):
        """The stored rows (dicts of ``columns``) of tasks start..stop-1 in task order, each task once (the row of
        the first chunk that holds it), reading ``window`` (default WINDOW) tasks at a time."""
        import pyarrow.compute as pc

        window = window or self.WINDOW
        cols = list(dict.fromkeys(["task", *columns]))
        stop = len(index.done) if stop is None else stop
        for lo in range(start, stop, window):
            hi = min(stop, lo + window)
            got: dict = {}
            for f, a, b in index.spans:
                if b < lo or a >= hi:
                    continue
                t = self._read(f, cols)
                task = t.column("task")
                t = t.filter(pc.and_(pc.greater_equal(task, lo), pc.less(task, hi)))
                for r in t.to_pylist():
                    got.setdefault(r["task"], r)
            for i in sorted(got):
                yield got[i]

    def load(self) -> tuple[dict, dict]:
        """({task: row dict}, stats {chunks, rows, duplicates}) of every stored chunk: the whole campaign in memory,
        for small campaigns and tests (the driver uses :meth:`index` and :meth:`rows`)."""
        idx = self.index()
        rows = {r["task"]: r for r in self.rows(idx, tuple(c.name for c in _schema()))}
        return rows, {"chunks": len(idx.spans), "rows": len(rows), "duplicates": idx.duplicates}

    def write_chunk(self, rows: list[dict]) -> Path:
        """Writes finished tasks (dicts with the schema's keys) as one new chunk; returns its path."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        if self._seq is None:
            files = self._chunk_files()
            self._seq = max((int(f.stem.split("-")[1]) for f in files), default=-1) + 1
        sch = _schema().with_metadata({META_KEY: self._cfg_text.encode(),
                                       b"thmb.seed": str(self.config.get("campaign", {}).get("seed")).encode(),
                                       b"thmb.format": FORMAT.encode()})
        table = pa.Table.from_pylist(rows, schema=sch)
        path = self.chunks / f"chunk-{self._seq:06d}.parquet"
        self._seq += 1
        _atomic_write(path, lambda p: pq.write_table(table, p, compression="zstd"))
        return path


@dataclass
class Index:
    """The stored tasks of a campaign directory: ``done[i]`` (numpy bool), the chunks with their task range."""

    done: object
    spans: list
    duplicates: int

    @property
    def count(self) -> int:
        return int(self.done.sum())
