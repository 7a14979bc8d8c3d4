"""Giving memory back to the operating system after heavy work (glibc only; a no-op elsewhere).

Two things held the lab's RSS after a storm of large edits.  A closed session's objects form
reference cycles (the scene's callbacks, viser's handles), so its field and scene arrays waited
for a full run of Python's cyclic collector (``Session.close`` now drops them at once, and a
close asks for a collection).  And glibc's allocator keeps freed memory: large NumPy
temporaries (a 1024^2 grid's float64 array is 8 MB) are served from the heap arenas once glibc's
*dynamic* mmap threshold has grown past them, and freed heap memory stays mapped.  So:

* :func:`tune_allocator` fixes the mmap threshold (blocks from ``MMAP_THRESHOLD`` up are mapped
  on their own and unmapped on free) and caps the number of arenas (one per thread by default,
  each keeping its own free memory);
* :func:`release` runs ``malloc_trim(0)`` (returns the free heap pages) ``DELAY_S`` later (the
  caller has dropped its temporaries by then), at most once per ``MIN_INTERVAL_S``, off the
  caller's thread: the lab calls it after a session closes and after a heavy edit or solve.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import logging
import threading
import time

log = logging.getLogger("hpfviz.server")

#: Blocks of this many bytes or more get their own mapping (returned to the OS when freed).
MMAP_THRESHOLD = 1 << 20
#: Most malloc arenas (glibc's default is 8 per core, each keeping its own free memory).
ARENA_MAX = 4
#: Shortest interval [s] between two trims.
MIN_INTERVAL_S = 1.0
#: A trim runs this long [s] after it is asked for: the caller's own temporaries are freed by then.
DELAY_S = 0.5

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD, _M_ARENA_MAX = -1, -3, -8
_lock = threading.Lock()
_last = 0.0
_pending = False
_collect = False


def _libc():
    name = ctypes.util.find_library("c")
    if not name:
        return None
    try:
        libc = ctypes.CDLL(name)
        libc.malloc_trim, libc.mallopt  # noqa: B018 - glibc only
    except (OSError, AttributeError):
        return None
    return libc


_LIBC = _libc()


def available() -> bool:
    return _LIBC is not None


def tune_allocator() -> bool:
    """Fix glibc's mmap threshold and cap its arenas (True when applied)."""
    if _LIBC is None:
        return False
    ok = _LIBC.mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
    ok &= _LIBC.mallopt(_M_TRIM_THRESHOLD, 4 * MMAP_THRESHOLD) == 1
    ok &= _LIBC.mallopt(_M_ARENA_MAX, ARENA_MAX) == 1
    return bool(ok)


def trim() -> None:
    """Return free heap memory to the operating system now."""
    if _LIBC is not None:
        _LIBC.malloc_trim(0)


def release(collect: bool = False) -> None:
    """:func:`trim` soon, in a background thread (coalesced: at most one per ``MIN_INTERVAL_S``);
    ``collect``: run Python's cyclic garbage collector first (a closed session's objects form
    cycles, and large arrays inside a cycle wait for a full collection otherwise)."""
    global _pending, _collect
    with _lock:
        _collect = _collect or collect
        if _pending:
            return
        _pending = True
    wait = max(DELAY_S, _last + MIN_INTERVAL_S - time.monotonic())

    def run():
        global _pending, _last, _collect
        time.sleep(wait)
        with _lock:
            _pending = False
            _last = time.monotonic()
            collect_now, _collect = _collect, False
        try:
            if collect_now:
                gc.collect()
            trim()
        except Exception:
            log.exception("malloc_trim")

    threading.Thread(target=run, name="hpfviz-trim", daemon=True).start()
