"""The output folder of a run of trials: rows streamed as they finish, and resumed from.

``run.json`` records the run's options (what decides its trials: seeds, counts, cell, skills;
not the engine or the number of workers) with a digest of the trial specs and of the job's
context. ``trials.jsonl`` gets one JSON line per finished trial, flushed and synced to disk
before the next, and ``trials.csv`` one CSV row (when the run has a CSV layout); both grow while
the run goes on. At the end :meth:`TrialStore.finish` rewrites ``trials.jsonl`` in spec order,
so a finished folder does not depend on the order trials finished in.

``--resume DIR`` opens the folder with ``resume=True``: the options are checked against
``run.json`` (any difference is refused, naming it), the finished rows are read back (a line cut
short by the interrupt is dropped, its trial runs again) and only the others run.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import signal
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

from tendtree.experiments.engine import Row
from tendtree.skills.errors import ConfigError, TendtreeError
from tendtree.skills.jsonio import write_json

RUN_JSON = "run.json"
TRIALS_JSONL = "trials.jsonl"
TRIALS_CSV = "trials.csv"
FORMAT = "tendtree.trials"
VERSION = 1

#: ``csv_row(row) -> dict`` of the streamed trials.csv.
CsvRow = Callable[[Row], dict[str, Any]]


def _differences(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    out = []
    for k in dict.fromkeys([*old, *new]):
        if old.get(k) != new.get(k):
            was, now = json.dumps(old.get(k)), json.dumps(new.get(k))
            if len(was) + len(now) > 160:  # a cell or a digest: name it, do not print it
                out.append(f"{k} differs")
            else:
                out.append(f"{k} {was} (now {now})")
    return out


class TrialStore:
    """The streamed rows of one run in ``out_dir``.

    Args:
        out_dir: the run's folder (created).
        command: what ran (``bench``, ``train``), recorded and checked.
        options: the options that decide the trials (plain data), recorded and checked.
        resume: continue the run in ``out_dir`` instead of starting one.
    """

    def __init__(
        self,
        out_dir: str | Path,
        command: str,
        options: Mapping[str, Any],
        *,
        resume: bool = False,
    ) -> None:
        self.dir = Path(out_dir)
        self.command = command
        self.options = dict(options)
        self.resume = resume
        self._csv_fields: list[str] | None = None
        self._csv_row: CsvRow | None = None
        self._jsonl: IO[str] | None = None
        self._csv: IO[str] | None = None
        self._writer: Any = None

    def stream_csv(self, fields: Sequence[str], csv_row: CsvRow) -> None:
        """Stream trials.csv too, with these columns (call before :meth:`open`)."""
        self._csv_fields, self._csv_row = list(fields), csv_row

    def open(self, specs_digest: str, context_digest: str) -> dict[str, Row]:
        """Start (or, resuming, check and reopen) the run; returns the finished rows by key.

        Raises:
            TendtreeError: resuming a folder that holds no run.
            ConfigError: resuming with options or trials other than the run's.
        """
        record = {
            "format": FORMAT,
            "version": VERSION,
            "command": self.command,
            "options": self.options,
            "specs": specs_digest,
            "context": context_digest,
        }
        done: dict[str, Row] = {}
        if self.resume:
            done = self._check(record)
        else:
            self.dir.mkdir(parents=True, exist_ok=True)
            write_json(self.dir / RUN_JSON, record)
        jsonl = self.dir / TRIALS_JSONL
        # rewrite what survived (a torn last line is gone), then append
        if True:
            tmp = jsonl.with_suffix(".jsonl.tmp")
            tmp.write_text("".join(json.dumps(r) + "\n" for r in done.values()))
            os.replace(tmp, jsonl)
        self._jsonl = open(jsonl, "a", encoding="utf-8")  # noqa: SIM115 - closed in close()
        if self._csv_fields is not None:
            self._csv = open(self.dir / TRIALS_CSV, "w", newline="", encoding="utf-8")  # noqa: SIM115
            self._writer = csv.DictWriter(self._csv, fieldnames=self._csv_fields)
            self._writer.writeheader()
            for row in done.values():
                self._write_csv(row)
            self._csv.flush()
        return done

    def _check(self, record: dict[str, Any]) -> dict[str, Row]:
        path = self.dir / RUN_JSON
        if not path.is_file():
            raise TendtreeError(f"--resume {self.dir}: no {RUN_JSON} there, so no run to resume")
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            raise TendtreeError(f"--resume {self.dir}: {RUN_JSON} is not readable: {e}") from None
        if not isinstance(old, dict) or old.get("format") != FORMAT:
            raise TendtreeError(f"--resume {self.dir}: {RUN_JSON} is not a tendtree run record")
        if old.get("command") != self.command:
            raise ConfigError(
                f"--resume {self.dir}: that folder holds a '{old.get('command')}' run, "
                f"not a '{self.command}' run"
            )
        diff = _differences(old.get("options") or {}, self.options)
        for k in ("specs", "context"):
            if old.get(k) != record[k] and not diff:
                diff.append(
                    "the trials differ (a skill or cell file changed since?)"
                    if k == "specs"
                    else "the skills differ (a skill file changed since?)"
                )
        if diff:
            raise ConfigError(
                f"--resume {self.dir}: the run there was started with other options: "
                f"{'; '.join(diff)}. Resume with the run's options, or give a new --out"
            )
        return self._read_rows()

    def _read_rows(self) -> dict[str, Row]:
        path = self.dir / TRIALS_JSONL
        rows: dict[str, Row] = {}
        if not path.is_file():
            return rows
        for line in path.read_text(encoding="utf-8").splitlines():
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue  # the line the interrupt cut short: its trial runs again
            if isinstance(row, dict) and isinstance(row.get("key"), str):
                rows[row["key"]] = row
        return rows

    def _write_csv(self, row: Row) -> None:
        if self._writer is not None and self._csv_row is not None:
            self._writer.writerow(self._csv_row(row))

    def append(self, row: Row) -> None:
        """Add one finished trial's row to trials.jsonl (synced) and trials.csv (flushed).

        A Ctrl-C arriving meanwhile is held until both files have the row, so an interrupted
        run never has a trial in one file and not in the other.
        """
        assert self._jsonl is not None, "append() before open()"
        with _sigint_deferred():
            self._jsonl.write(json.dumps(row) + "\n")
            self._jsonl.flush()
            os.fsync(self._jsonl.fileno())
            if self._csv is not None:
                self._write_csv(row)
                self._csv.flush()

    def finish(self, rows: Sequence[Row]) -> None:
        """Rewrite trials.jsonl with every row in spec order (atomically) and close."""
        self.close()
        tmp = self.dir / (TRIALS_JSONL + ".tmp")
        tmp.write_text("".join(json.dumps(r) + "\n" for r in rows), encoding="utf-8")
        os.replace(tmp, self.dir / TRIALS_JSONL)

    def close(self) -> None:
        for f in (self._jsonl, self._csv):
            if f is not None:
                f.close()
        self._jsonl = self._csv = None
        self._writer = None


@contextlib.contextmanager
def _sigint_deferred() -> Iterator[None]:
    """Hold SIGINT for the block (main thread only) and deliver it when the block ends."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if caught:
            if callable(previous):
                previous(signal.SIGINT, None)
            elif previous != signal.SIG_IGN:
                raise KeyboardInterrupt
