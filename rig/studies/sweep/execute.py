"""Running a sweep: the runs not yet in the output, handed to the workers in chunks by one loop.

Every executor (:class:`rig.studies.sweep.pool.Pool`) is driven by the same loop
(:class:`_Drive`): two chunks per worker in flight, collected as they finish, each chunk's
rows flushed to the output's parts at once. ``--resume`` skips every run whose ``run_key``
is already in the output.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

from rig.studies.sweep.expand import expand
from rig.studies.sweep.pool import Pool
from rig.studies.sweep.progress import Progress
from rig.studies.sweep.run import one_line, run_chunk
from rig.studies.sweep.spec import Spec
from rig.studies.sweep.table import PartWriter, columns, consolidate, read_table


@dataclass
class Outcome:
    """What :func:`sweep` did."""

    rows: list  # the whole table, in run order
    ran: int  # runs executed by this call
    skipped: int  # runs found in the output (--resume)
    total: int  # runs of the spec
    wall_s: float
    pool: str
    interrupted: bool = False


def sweep(
    spec: Spec, out, workers=None, scheduler=None, resume=False, limit=None, chunk=None, progress=True, stream=None
) -> Outcome:
    """Run a sweep into the folder ``out``; see the module docstring.

    Parameters
    ----------
    workers : int, optional
        Process-pool size (default: every core); 0 runs in this process. With
        ``scheduler="local"`` the LocalCluster's worker count.
    scheduler : str, optional
        A Dask scheduler address (``tcp://host:8786``) or ``"local"``.
    resume : bool
        Skip the runs whose ``run_key`` is in ``out`` already. Without it, an ``out``
        holding results is refused.
    limit : int, optional
        Run at most this many (new) runs, then stop (the rest: ``resume``).
    chunk : int, optional
        Runs per task (default: adaptive, ~2 s of work per task).
    """
    out = Path(out)
    runs = expand(spec)
    todo, skipped = _todo(runs, out, resume, limit)
    t0 = time.monotonic()
    pool = Pool(workers, scheduler) if todo else None  # before anything is written: it may fail
    out.mkdir(parents=True, exist_ok=True)
    if spec.raw:
        (out / "spec.yaml").write_text(yaml.safe_dump(spec.raw, sort_keys=False))
    bar = Progress(len(todo), enabled=progress, stream=stream)
    writer = PartWriter(out, columns(spec))
    drive = _Drive(pool, todo, writer, bar, chunk)
    interrupted, failure = False, None
    try:
        if todo:
            drive.run()
    except KeyboardInterrupt:
        interrupted = True
    except Exception as exc:
        failure = exc
    finally:
        writer.flush()
        bar.close()
        if pool is not None:
            pool.close(cancel=True)
    rows = consolidate(out, spec, runs)
    if failure is not None:
        raise RuntimeError(
            f"the sweep stopped: {one_line(failure)}; {len(rows)} of {len(runs)} runs are in {out}: --resume continues"
        ) from failure
    return Outcome(
        rows=rows,
        ran=drive.done,
        skipped=skipped,
        total=len(runs),
        wall_s=time.monotonic() - t0,
        pool=pool.description if pool else "-",
        interrupted=interrupted,
    )


def _todo(runs, out: Path, resume: bool, limit) -> tuple:
    """(the runs to execute now, how many are in ``out`` already); refuses a used ``out`` without resume."""
    have = read_table(out) if out.exists() else []
    if have and not resume:
        raise RuntimeError(
            f"{out} already holds results of a sweep ({len(have)} runs): "
            "--resume to continue it, or choose another --out"
        )
    done = {r["run_key"] for r in have}
    todo = [r for r in runs if r["run_key"] not in done]
    skipped = len(runs) - len(todo)
    if limit is not None:
        todo = todo[: max(0, int(limit))]
    return todo, skipped


class _Drive:
    """The one loop for every executor: keep 2 chunks per worker in flight, collect as they finish.

    ``done`` counts the runs collected, also when :meth:`run` is left by an exception
    (Ctrl-C, a lost worker): every chunk that had finished by then is collected first.
    Chunks start at one run, then grow to about ``TARGET_TASK_S`` of work (at most 256
    runs), never so large that a worker would sit idle at the end.
    """

    TARGET_TASK_S = 2.0

    def __init__(self, pool: Pool, todo, writer: PartWriter, bar: Progress, chunk=None):
        self.pool, self.todo, self.writer, self.bar, self.chunk = pool, todo, writer, bar, chunk
        self.done = 0
        self.pending = {}  # future -> its submission number (chunks are collected in that order)
        self.pos = 0
        self.submitted = 0
        self.per_run_s = None  # measured wall time of one run on a worker [s]

    def size(self) -> int:
        """Runs in the next chunk."""
        if self.chunk:
            return int(self.chunk)
        if self.per_run_s is None:
            return 1
        by_time = int(self.TARGET_TASK_S / max(self.per_run_s, 1e-6))
        by_share = math.ceil((len(self.todo) - self.pos) / (2 * self.pool.slots))  # never starve a worker
        return max(1, min(256, by_time, by_share))

    def collect(self, fut) -> None:
        self.pending.pop(fut)
        rows = fut.result()  # run_one never raises: an exception here is a lost worker or Ctrl-C
        self.done += len(rows)
        walls = [r["wall_s"] for r in rows if r.get("wall_s")]
        if walls:
            m = sum(walls) / len(walls)
            self.per_run_s = m if self.per_run_s is None else 0.7 * self.per_run_s + 0.3 * m
        self.writer.add(rows)
        self.bar.add(rows)

    def run(self) -> None:
        try:
            while self.pos < len(self.todo) or self.pending:
                while self.pos < len(self.todo) and len(self.pending) < 2 * self.pool.slots:
                    part = self.todo[self.pos : self.pos + self.size()]
                    self.pos += len(part)
                    self.pending[self.pool.executor.submit(run_chunk, part)] = self.submitted
                    self.submitted += 1
                finished, _ = cf.wait(list(self.pending), timeout=1.0, return_when=cf.FIRST_COMPLETED)
                for fut in sorted(finished, key=self.pending.get):
                    self.collect(fut)
                if not finished:
                    self.bar.draw(force=True)
        except BaseException:
            for fut in sorted(self.pending, key=self.pending.get):
                if fut.done() and not fut.cancelled() and fut.exception() is None:
                    self.collect(fut)
            raise
