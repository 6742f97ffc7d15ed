"""The JIT decorators of the rig's numeric kernels, and the on-disk cache keyed on their sources.

The kernels (dynamics, friction, stick–slip integrator, encoder, estimator, laws, the batch
engine's loop) are plain Python over numpy arrays in the subset numba compiles; each module
that holds one imports its decorators from here. With numba installed (``requirements.txt``)
every decorated function is compiled on first use and its machine code cached on disk
(``make`` warms the cache: ``python -m rig.engines.closed_loop``); with ``DD_RIG_NO_JIT=1`` in
the environment, or without numba, the same source runs interpreted — slowly, to the same
bits (``test/engines/test_kernel.py``). No ``fastmath``: every operation is IEEE-754 double in the
order written and the elementary functions are libm's, so a node and the batch engine
produce the same floating-point numbers.

The cache
---------
numba's cache checks only the source file of the function it loads, not the modules of the
functions that one calls (their code is linked into the caller's cache entry), nor the
module-level constants it froze. So the cache directory is named by a hash of the sources
of every kernel module (:func:`kernel_sources`: every module of the project with a function
decorated by ``@jit`` or ``@jit_noalloc``, and this one): ``NUMBA_CACHE_DIR`` =
``<cache root>/<hash>``, set before numba is imported (or numba's configuration reloaded
when it already was). Any change to any kernel
source selects a new, empty directory, so a stale cache can never run. The cache root is
``$DD_RIG_CACHE_DIR``, else ``$XDG_CACHE_HOME/dd_rig/numba``, else ``~/.cache/dd_rig/numba``.
A kernel module takes its constants only from kernel modules (``test/engines/test_kernel.py`` checks
it), so every constant numba freezes is covered by the hash.
"""

from __future__ import annotations

import hashlib
import os
import re
import sys
from pathlib import Path

#: The project's source root: the folder holding ``rig/`` and the node packages.
SOURCE_ROOT = Path(__file__).resolve().parents[2]
#: Top-level packages whose modules may hold kernels.
KERNEL_PACKAGES = ("rig", "robot_sim_node", "encoder_node", "controller_node")
#: A kernel module is one with a line that decorates a function with these decorators.
KERNEL_DECORATOR = re.compile(r"^@jit(_noalloc)?$", re.MULTILINE)


def kernel_sources(root: Path = SOURCE_ROOT) -> list[Path]:
    """This module and every module of :data:`KERNEL_PACKAGES` that defines a kernel, sorted."""
    found = {(root / "rig" / "base" / "jit.py").resolve()}
    for pkg in KERNEL_PACKAGES:
        for path in (root / pkg).glob("**/*.py"):
            if KERNEL_DECORATOR.search(path.read_text(encoding="utf-8")):
                found.add(path.resolve())
    return sorted(found)


def sources_hash(root: Path = SOURCE_ROOT) -> str:
    """SHA-256 (first 16 hex digits) over the kernel sources' relative paths and bytes."""
    h = hashlib.sha256()
    for path in kernel_sources(root):
        h.update(str(path.relative_to(root)).encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


def cache_root() -> Path:
    """Where the hash-named cache directories live (module docstring)."""
    if os.environ.get("DD_RIG_CACHE_DIR"):
        return Path(os.environ["DD_RIG_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "dd_rig" / "numba"


def cache_dir() -> Path:
    """The numba cache directory of the current kernel sources."""
    return cache_root() / sources_hash()


def _use_cache_dir() -> None:
    os.environ["NUMBA_CACHE_DIR"] = str(cache_dir())
    if "numba" in sys.modules:  # imported before us: make it read the directory again
        sys.modules["numba"].core.config.reload_config()


try:  # pragma: no branch
    if os.environ.get("DD_RIG_NO_JIT", "") not in ("", "0"):
        raise ImportError("DD_RIG_NO_JIT is set")
    _use_cache_dir()
    import numba

    def jit(fn):
        """Compile ``fn`` (numba, cached, nogil, reference counting on: it may allocate)."""
        return numba.njit(cache=True, nogil=True)(fn)

    def jit_noalloc(fn):
        """Compile ``fn`` without numba's reference counting (NRT): for functions that allocate
        nothing, where the atomic inc/dec of every array argument around every call would
        cost more than the arithmetic of these small, deeply nested functions."""
        return numba.njit(cache=True, nogil=True, _nrt=False)(fn)

    JIT = True
except ImportError:  # the same source, interpreted

    def jit(fn):
        """Interpreted: ``fn`` itself."""
        return fn

    jit_noalloc = jit
    JIT = False


def interpreted(fn):
    """The Python source function of a kernel (``fn`` itself when not compiled): numpy arrays
    in, numpy arrays out, for callers outside the kernels that want the same equation."""
    return getattr(fn, "py_func", fn)
