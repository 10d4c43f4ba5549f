"""Progress of running tasks, reported to the process that started them.

A task reports the fraction of its work done through `reporter(key)`: inside a Dask worker as a structured event
(`Worker.log_event` under `TOPIC`, which the client receives through `Client.subscribe_topic`), in this process as a
direct call of the listener installed by `listening`. Progress only reports: nothing a task computes depends on it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar

TOPIC = "mpc_mass-progress"
Listener = Callable[[str, float], None]  # (task key, fraction done in [0, 1])
_LISTENER: ContextVar[Listener | None] = ContextVar("mpc_mass_progress_listener", default=None)


def _worker():
    """Return the Dask worker running this code, or None outside one."""
    try:
        from distributed import get_worker

        return get_worker()
    except (ImportError, ValueError):
        return None


def reporter(key: str) -> Callable[[float], None]:
    """Return a callable taking the fraction done (0..1) of the task `key`, delivered to whoever listens (or no one)."""
    worker = _worker()
    if worker is not None:
        return lambda fraction: worker.log_event(TOPIC, {"key": key, "fraction": float(fraction)})
    listener = _LISTENER.get()
    if listener is None:
        return lambda fraction: None
    return lambda fraction: listener(key, float(fraction))


@contextmanager
def listening(listener: Listener | None, client=None) -> Iterator[None]:
    """Deliver the progress reported while the block runs to `listener(key, fraction)`: from this process, and from
    the workers of `client` when one is given."""
    if listener is None:
        yield
        return
    token = _LISTENER.set(listener)
    if client is not None:
        client.subscribe_topic(TOPIC, lambda event: listener(event[1]["key"], event[1]["fraction"]))
    try:
        yield
    finally:
        _LISTENER.reset(token)
        if client is not None:
            client.unsubscribe_topic(TOPIC)
