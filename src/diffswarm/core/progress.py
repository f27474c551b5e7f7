"""A progress bar on stderr (tqdm), or nothing."""

from __future__ import annotations


class _Silent:
    def update(self, n=1):
        pass

    def close(self):
        pass


def bar(total: int, desc: str, enabled: bool):
    """A tqdm bar of ``total`` iterations that appears after a second, or a silent stand-in."""
    if not enabled:
        return _Silent()
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="it", delay=1.0, leave=False)


def tasks_bar(total: int, done: int, desc: str, enabled: bool):
    """A tqdm bar over the tasks of a study (those already done counted from the start), with ETA."""
    if not enabled:
        return _Silent()
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=done, desc=desc, unit="task", leave=False, smoothing=0.1)
