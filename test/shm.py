"""Fast DDS shared-memory files left by SIGKILLed processes (/dev/shm/fastrtps_*).

:func:`stale_cleanup` is a context manager for tests that kill: on exit it removes the
fastrtps files that appeared during the test and no live process has open or mapped.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

SHM = Path("/dev/shm")


def _files() -> set[str]:
    try:
        return {p.name for p in SHM.iterdir() if p.name.startswith("fastrtps_")}
    except OSError:
        return set()


def _in_use() -> set[str]:
    used = set()
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            for line in (proc / "maps").read_text().splitlines():
                if "/dev/shm/" in line:
                    used.add(line.split("/dev/shm/", 1)[1].split()[0])
            for fd in (proc / "fd").iterdir():
                target = os.readlink(fd)
                if target.startswith("/dev/shm/"):
                    used.add(target[len("/dev/shm/"):].split()[0])
        except OSError:
            continue
    return used


@contextlib.contextmanager
def stale_cleanup():
    before = _files()
    try:
        yield
    finally:
        new = _files() - before
        if new:
            used = _in_use()
            for name in new - used:
                with contextlib.suppress(OSError):
                    (SHM / name).unlink()
