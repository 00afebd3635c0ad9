"""A small on-disk cache for derived data that is slow to recompute (e.g. the covering balls of a
robot's collision meshes), keyed by content hashes, in the user's cache folder.

Folder: ``$MANIPPLAN_CACHE_DIR``, else ``$XDG_CACHE_HOME/manipplan``, else ``~/.cache/manipplan``.
It holds ``balls/`` (covering balls of meshes), ``geometry/`` (URDF collision models),
``mesh/`` (scene mesh files' arrays), ``numba/`` (compiled kernels, :mod:`manipplan._numba`),
``native/`` (the compiled checker's library, :mod:`manipplan.collision.native`), ``tables/``
(the compiled checker's self-pair cell tables and swept hulls, :mod:`manipplan.collision.native.tables`),
``pieces/`` (the convex pieces of meshes) and ``hulls/`` (the convex hulls of big meshes), both
as their hulls' points and triangles (:mod:`manipplan.collision.meshes`).
The cache is an optimization only: unreadable, unwritable or corrupt entries are ignored (and
recomputed). ``MANIPPLAN_CACHE_DIR=off`` turns it off.
"""

from __future__ import annotations

import functools
import hashlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

VERSION = "1"  # bump when the meaning of cached entries changes


def cache_dir() -> Path | None:
    """The cache folder (not created), or None when caching is off."""
    env = os.environ.get("MANIPPLAN_CACHE_DIR")
    if env:
        return None if env.lower() in ("off", "0", "none") else Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "manipplan"


def key(*parts: object) -> str:
    """A hex key from the parts (bytes as they are, everything else by ``repr``)."""
    h = hashlib.sha256(VERSION.encode())
    for p in parts:
        h.update(p if isinstance(p, bytes) else repr(p).encode())
        h.update(b"\0")
    return h.hexdigest()[:40]


def file_digest(path: str | os.PathLike[str]) -> str | None:
    """sha256 of a file's bytes, or None if it cannot be read (memoized per path, size and
    modification time: a robot's meshes are hashed once per process)."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return _digest(str(path), st.st_size, st.st_mtime_ns)


@functools.lru_cache(maxsize=1024)
def _digest(path: str, size: int, mtime_ns: int) -> str | None:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def load_arrays(kind: str, k: str) -> dict[str, np.ndarray] | None:
    d = cache_dir()
    if d is None:
        return None
    p = d / kind / f"{k}.npz"
    try:
        with np.load(p, allow_pickle=False) as z:
            return {n: z[n] for n in z.files}
    except (OSError, ValueError, KeyError, EOFError):
        return None


def save_arrays(kind: str, k: str, **arrays: np.ndarray) -> None:
    d = cache_dir()
    if d is None:
        return
    folder = d / kind
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, folder / f"{k}.npz")  # atomic: readers see the old entry or the new one
    except OSError:
        try:
            os.unlink(tmp)  # type: ignore[possibly-undefined]
        except (OSError, NameError):
            pass


def entry_path(kind: str, k: str, suffix: str) -> Path | None:
    """Where the entry ``k`` of ``kind`` lives (a file ``<cache>/<kind>/<k><suffix>``; it may not
    exist), or None when caching is off."""
    d = cache_dir()
    return None if d is None else d / kind / f"{k}{suffix}"


def save_file(kind: str, k: str, suffix: str, write: Callable[[str], object]) -> None:
    """Store an entry that ``write(path)`` writes to a file (atomically: a temporary file in the
    same folder, then renamed); any failure leaves no entry."""
    target = entry_path(kind, k, suffix)
    if target is None:
        return
    tmp = None
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=target.parent, suffix=".tmp")
        os.close(fd)
        write(tmp)
        os.replace(tmp, target)
    except Exception:  # noqa: BLE001 - an optimization only (OSError, or the writer's own errors)
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass


def load_for_file(kind: str, path: str | os.PathLike[str], *names: str) -> dict[str, np.ndarray] | None:
    """Arrays derived from a file's content (e.g. a mesh file's vertices and triangles), stored by
    :func:`save_for_file` for a file with the same bytes; None if absent or missing a name."""
    digest = file_digest(path)
    hit = load_arrays(kind, key(kind, digest)) if digest is not None else None
    if hit is None or any(n not in hit for n in names):
        return None
    return hit


def save_for_file(kind: str, path: str | os.PathLike[str], **arrays: np.ndarray) -> None:
    """Store arrays derived from a file's content (see :func:`load_for_file`)."""
    digest = file_digest(path)
    if digest is not None:
        save_arrays(kind, key(kind, digest), **arrays)
