"""An answer begun elsewhere (e.g. on the compiled library's own thread) and read later."""

from __future__ import annotations

from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


class Pending(Generic[T]):
    """Call it for the answer (waiting for it if it is not there yet); :meth:`ready` says whether
    calling it now would wait for another thread (``ready`` None: the answer is computed when read,
    here, so reading never waits for another thread)."""

    def __init__(self, answer: Callable[[], T], ready: Callable[[], bool] | None = None) -> None:
        self._answer = answer
        self._ready = ready

    def __call__(self) -> T:
        return self._answer()

    def ready(self) -> bool:
        return True if self._ready is None else bool(self._ready())
