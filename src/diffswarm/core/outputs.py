"""Output sets written whole: every file of a command (results, figures, summary) is written into
a temporary folder beside the target, with a completion mark, and moved into place only when all
of them were written::

    out/                      the set in place
    out/.diffswarm-set.json   the mark: which command, config (SHA-256 and text), seed, version,
                              files, and whether the run completed or diverged
    .out.tmp-PID/             the set being written (beside out, on the same filesystem)

Replacing an existing set is an atomic exchange of the two folders (Linux ``renameat2`` with
RENAME_EXCHANGE), so a kill -9 at any moment leaves the old set or the new one at ``out``,
never a mix. Where the exchange is not available it falls back to two renames, whose window
leaves the old set beside ``out`` as ``.out.old-PID``. A folder that is not a diffswarm set is
never replaced, even with ``--force``, unless it is empty.
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import os
import shutil
import threading
import time
from pathlib import Path

from .._version import __version__
from ..errors import ConfigError, DiffswarmError, OutputExistsError

MARK = ".diffswarm-set.json"


class OutputError(DiffswarmError):
    """The outputs could not be written; the earlier set (if any) is untouched."""


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2 RENAME_EXCHANGE); False where unavailable."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    return fn(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE) == 0


def read_mark(out: Path) -> dict | None:
    """The completion mark of an output set.

    Parameters
    ----------
    out : Path
        The output folder.

    Returns
    -------
    dict or None
        The parsed ``.diffswarm-set.json``, or None when it is missing or unreadable.
    """
    try:
        return json.loads((Path(out) / MARK).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def _missing(folder: Path) -> list:
    """The folders of ``folder`` and its parents that do not exist yet, innermost first."""
    out = []
    while not folder.exists() and folder != folder.parent:
        out.append(folder)
        folder = folder.parent
    return out


def unwritable(folder) -> str:
    """Why nothing can be created in ``folder`` (or, where it does not exist yet, in its nearest
    existing parent, where it would be made), or "" when something can. Tried by making and
    removing an empty folder, which also holds where permissions do not apply (root) and on
    read-only or virtual filesystems.

    Parameters
    ----------
    folder : str or Path
        The folder that will hold the outputs.

    Returns
    -------
    str
        The reason, e.g. "a parent is a file, not a folder" or "Permission denied"; "" if writable.
    """
    folder = Path(folder).absolute()
    missing = _missing(folder)
    base = missing[-1].parent if missing else folder
    if not base.is_dir():
        return f"{base} is a file, not a folder"
    probe = base / f".diffswarm-probe-{os.getpid()}-{threading.get_ident()}"
    try:
        probe.mkdir()
        probe.rmdir()
    except OSError as exc:
        return exc.strerror or str(exc)
    return ""


def check_file(path, field: str = "out") -> Path:
    """Refuse, before any work, an output file that cannot be written: a folder at ``path``, a
    missing parent folder, a parent that is a file, or a parent in which nothing can be created.

    Parameters
    ----------
    path : str or Path
        The output file.
    field : str, optional
        The option or argument named in the error (``--out`` on the command line).

    Returns
    -------
    Path
        ``path`` as a Path.

    Raises
    ------
    ConfigError
        The parent folder does not exist, or is a file.
    OutputError
        ``path`` is a folder, or nothing can be written in its parent.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"cannot write {path}: it is a folder, not a file")
    parent = path.parent
    if not parent.exists():
        above = next((p for p in parent.parents if p.exists()), None)
        if above is not None and not above.is_dir():
            raise ConfigError(field, f"cannot write {path}: {above} is a file, not a folder")
        raise ConfigError(field, f"the folder {parent} does not exist")
    if not parent.is_dir():
        raise ConfigError(field, f"cannot write {path}: {parent} is a file, not a folder")
    reason = unwritable(parent)
    if reason:
        raise OutputError(f"cannot write {path}: {reason}")
    return path


def write_file(path, write) -> Path:
    """``write(tmp)`` into a temporary file beside ``path``, renamed into place when whole
    (``diffswarm.core.dataset.write_whole``); an operating-system error on the way (a full
    disk, a folder that became read-only) is an :class:`OutputError` naming ``path``, and
    nothing is left behind.

    Parameters
    ----------
    path : str or Path
        The output file.
    write : callable
        ``write(tmp_path)`` writes the whole file.

    Returns
    -------
    Path
        ``path``.
    """
    from .dataset import write_whole

    try:
        return write_whole(Path(path), write)
    except OSError as exc:
        if exc.filename is None and not exc.strerror:
            raise
        raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None


class OutputSet:
    """``with OutputSet(out, force).writing() as tmp: ...`` writes into ``tmp``; call
    :meth:`commit` to move it into place. Check the target with :meth:`check` before computing.

    Parameters
    ----------
    out : str or Path
        The output folder.
    force : bool, optional
        Replace an earlier set at ``out``.
    command : str, optional
        The command name recorded in the mark.
    """

    def __init__(self, out, force: bool = False, command: str = ""):
        self.out = Path(out).absolute()
        self.force, self.command = force, command
        self.tmp = self.out.parent / f".{self.out.name}.tmp-{os.getpid()}"

    def check(self) -> None:
        """Refuse before any work: a file in the way, an existing set without ``force``, a folder
        that is not a set, or a parent folder that cannot be written. Nothing is created (the
        missing parents are made by :meth:`begin`), so a refusal later on leaves no trace."""
        out = self.out
        if not out.name or out == Path(out.anchor):
            raise OutputError(f"--out must name a folder below {out.anchor or '/'}, got {out}")
        if out.exists() and not out.is_dir():
            raise OutputExistsError(f"{out} exists and is a file, not an output folder")
        self.existed = out.is_dir() and any(out.iterdir())
        if self.existed:
            self._check_set(out)
        reason = unwritable(out.parent)
        if reason:
            raise OutputError(f"cannot write the output folder {out}: {reason}")

    def _check_set(self, out: Path) -> None:
        """``out`` must be an earlier set holding only its own files, and ``--force`` given."""
        mark = read_mark(out)
        if mark is None:
            raise OutputExistsError(f"{out} exists and is not a diffswarm output folder (no {MARK}); choose another --out")
        if not self.force:
            raise OutputExistsError(f"{out} holds the outputs of an earlier run; pass --force to replace them")
        foreign = sorted(p.name for p in out.iterdir() if p.name not in set(mark.get("files", [])) | {MARK})
        if foreign:  # replacing the set would delete them: refuse rather than guess
            raise OutputExistsError(f"{out} holds {foreign[0]!r}, which the earlier run did not write; move it out of "
                                    "the folder first (--force replaces only a run's own files)")

    def begin(self) -> Path:
        """A fresh temporary folder to write the set into (and the missing parents of ``out``).

        Returns
        -------
        Path
            The temporary folder (emptied), beside ``out``.
        """
        self._clean_stale()
        shutil.rmtree(self.tmp, ignore_errors=True)
        self._made = _missing(self.out.parent)
        try:
            self.tmp.mkdir(parents=True)
        except OSError as exc:
            self._remove_made()
            raise OutputError(f"cannot write the output folder {self.out}: {exc.strerror or exc}") from None
        return self.tmp

    def abort(self) -> None:
        """Remove the temporary folder and the parents :meth:`begin` made; ``out`` is left as it was."""
        shutil.rmtree(self.tmp, ignore_errors=True)
        self._remove_made()

    def _remove_made(self) -> None:
        for folder in getattr(self, "_made", ()):  # innermost first; only if still empty
            try:
                folder.rmdir()
            except OSError:
                break
        self._made = []

    def commit(self, config_text: str, seed, status: str = "complete", **extra) -> Path:
        """Write the mark, then move the set into place as a whole.

        Parameters
        ----------
        config_text : str
            The scenario's TOML (stored with its SHA-256).
        seed : int
            The master seed (stored as text).
        status : str, optional
            'complete' or 'diverged'.
        **extra
            Further entries of the mark.

        Returns
        -------
        Path
            ``out``, now holding the new set.
        """
        files = sorted(p.name for p in self.tmp.iterdir())
        mark = {"command": self.command, "status": status, "config_sha256": hashlib.sha256(config_text.encode()).hexdigest(),
                "config": config_text, "seed": str(seed), "diffswarm_version": __version__, "files": files,
                "written": time.strftime("%Y-%m-%dT%H:%M:%S%z"), **extra}
        try:
            with open(self.tmp / MARK, "w", encoding="utf-8") as f:
                json.dump(mark, f, indent=1)
                f.flush()
                os.fsync(f.fileno())
        except OSError as exc:
            self.abort()
            raise OutputError(f"cannot write the outputs' mark: {exc.strerror or exc}; {self.out} is unchanged") from None
        # what is at ``out`` now must still be what check() allowed (another run may have written it meanwhile)
        if self.out.exists():
            try:
                if not self.out.is_dir() or (not self.existed and any(self.out.iterdir())):
                    raise OutputExistsError(f"{self.out} appeared while this run computed (another run?); its outputs are "
                                            "kept and this run's are not written")
                if self.existed:
                    self._check_set(self.out)
            except OutputExistsError:
                self.abort()
                raise
        try:
            if not self.out.exists():
                os.rename(self.tmp, self.out)
            elif _exchange(self.tmp, self.out):
                shutil.rmtree(self.tmp, ignore_errors=True)  # the old set, now at tmp
            else:
                self._two_renames()
        except OSError as exc:
            self.abort()
            raise OutputError(f"cannot move the outputs into {self.out}: {exc.strerror or exc}; the earlier outputs are untouched") from None
        return self.out

    def _two_renames(self) -> None:
        """Where the exchange is missing: old set aside, new set in, old set removed; if the second
        rename fails, the old set goes back."""
        old = self.out.parent / f".{self.out.name}.old-{os.getpid()}"
        os.rename(self.out, old)
        try:
            os.rename(self.tmp, self.out)
        except OSError:
            os.rename(old, self.out)
            raise
        shutil.rmtree(old, ignore_errors=True)

    def _clean_stale(self) -> None:
        """Remove temporary folders of earlier writers of this set that are no longer alive."""
        for p in self.out.parent.glob(f".{self.out.name}.tmp-*") if self.out.parent.exists() else ():
            try:
                pid = int(p.name.rsplit("-", 1)[1])
                os.kill(pid, 0)
            except ProcessLookupError:
                shutil.rmtree(p, ignore_errors=True)
            except (ValueError, PermissionError, OSError):
                pass


__all__ = ["MARK", "OutputError", "OutputSet", "check_file", "read_mark", "unwritable", "write_file"]
