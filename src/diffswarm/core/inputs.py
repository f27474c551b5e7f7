"""What an input stage (a target trajectory, a fault or attack model) sees: :class:`InputContext`.

Input stages make the world change: w°(i) moves, nodes fail, links drop, nodes lie. Their random
draws come from each run's own input stream, child (run, INPUT_STREAM, purpose) of
SeedSequence(seed), apart from the run's noise (:mod:`diffswarm.core.batch`); ``purpose`` is a
stable hash of the stage's name, so two input stages never share draws. Draws are made per run and
tiled to the rows, so every point and algorithm of a run sees the same failures and the same
random walk (common random numbers), and run j's draws do not depend on the other runs of its
batch. A stage's ``memory`` (a dict) lives for the whole simulation of a batch.
"""

from __future__ import annotations

import warnings
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from .batch import Rows


def read_matrix(path, field: str, base_dir=None, booleans: bool = False) -> np.ndarray:
    """The numbers of a file that a config field names (``initial.file``, ``graph.adjacency_file``):
    a .npy array, else a CSV table, as a 2-D float array of finite values. Anything else is a
    one-line ConfigError naming the field and the file: a missing file, a folder or a device, a
    pickle (never loaded), an .npz, an array of strings, objects, complex numbers or records, text
    that is not numbers, NaN or infinity.

    Parameters
    ----------
    path : str or pathlib.Path
        The file, as the config gives it.
    field : str
        The config field, for messages.
    base_dir : pathlib.Path, optional
        Directory a relative ``path`` is resolved against.
    booleans : bool, optional
        Accept a .npy array of booleans (an adjacency matrix) as 0/1.

    Returns
    -------
    numpy.ndarray
        (rows, columns) float64, finite.

    Raises
    ------
    ConfigError
        Naming ``field``, the file and what is wrong.
    """
    p = Path(path)
    if not p.is_absolute() and base_dir is not None:
        p = Path(base_dir) / p
    if not p.exists():
        raise ConfigError(field, f"file not found: {p}")
    if p.is_dir():
        raise ConfigError(field, f"{p} is a folder, not a .npy or CSV file")
    if not p.is_file():  # a pipe or a device could block or never end
        raise ConfigError(field, f"{p} is not a regular file")
    if p.suffix.lower() == ".npy":
        with open(p, "rb") as f:
            head = f.read(6)
        # numpy calls anything without its header "pickled": tell a pickle from another file
        if not head.startswith(b"\x93NUMPY") and not head.startswith(b"\x80") and not head.startswith(b"PK"):
            raise ConfigError(field, f"{p} is not a .npy file (it has no NumPy header): save it with numpy.save, "
                                     "or give a CSV file a .csv name")
    try:
        if p.suffix.lower() == ".npy":
            x = np.load(p, allow_pickle=False, mmap_mode="r")  # mapped: the dtype and shape are checked before a copy
        else:
            with warnings.catch_warnings():  # an empty file: the shape check below says so
                warnings.simplefilter("ignore")
                x = np.loadtxt(p, delimiter=",", ndmin=2, dtype=float)
    except (OSError, ValueError, EOFError) as exc:  # ValueError: a pickle, text that is not numbers, a bad header
        text = " ".join(str(exc).split())
        if "pickle" in text or "Python objects" in text:  # never unpickled: loading a pickle runs its code
            raise ConfigError(field, f"{p} holds pickled Python objects, which are never loaded: save an array of numbers") from None
        raise ConfigError(field, f"cannot read {p}: {text}") from None
    if not isinstance(x, np.ndarray):  # an .npz archive named .npy
        raise ConfigError(field, f"{p} is not a single .npy array (an .npz archive?)")
    allowed = "biuf" if booleans else "iuf"
    if x.dtype.kind not in allowed:
        what = {"U": "strings", "S": "bytes", "O": "Python objects", "c": "complex numbers", "V": "records",
                "M": "dates", "m": "time spans", "b": "booleans"}.get(x.dtype.kind, str(x.dtype))
        raise ConfigError(field, f"{p} must hold real numbers, got an array of {what} (dtype {x.dtype})")
    if x.ndim != 2:
        raise ConfigError(field, f"{p} must hold a 2-D array (a table), got shape {x.shape}")
    if x.size == 0:
        raise ConfigError(field, f"{p} holds no numbers (shape {x.shape})")
    x = np.array(x, dtype=float)  # a copy in memory: the mapped file is released
    if not np.isfinite(x).all():
        raise ConfigError(field, f"{p} must hold finite numbers (no NaN or infinity)")
    return x


def purpose_of(name: str) -> int:
    """A stable stream id for an input stage called ``name`` (crc32: the same on every machine).

    Parameters
    ----------
    name : str
        The input stage's name.

    Returns
    -------
    int
        crc32 of the UTF-8 name.
    """
    return zlib.crc32(name.encode("utf-8"))


def label(kind: str, name: str, params: dict) -> str:
    """'target circle(radius=30.0, ...)': how an input stage is named (in a Dataset's attributes,
    and in the state name of its memory).

    Parameters
    ----------
    kind : str
        The stage kind, e.g. 'target' or 'fault'.
    name : str
        The stage's registered name.
    params : dict
        Its parameters, name -> value.

    Returns
    -------
    str
        ``"kind name(k=v, ...)"``.
    """
    args = ", ".join(f"{k}={np.asarray(v).tolist()!r}" for k, v in params.items())
    return f"{kind} {name}({args})"


@dataclass
class InputContext:
    """The batch and the swarm as an input stage sees them at the start of iteration i."""

    rows: Rows  # who each row is (point, algorithm, run)
    N: int  # nodes
    M: int  # dimension of w
    memory: dict  # the stage's own state across iterations
    purpose: int  # its stream id
    x: np.ndarray | None = None  # (B, N, M) positions x_{k,i} (None on static networks)
    alive: np.ndarray | None = None  # (B, N) nodes alive this iteration (None: all)
    dt: np.ndarray | float = 1.0  # time step per row (B, 1) (1 on static networks)
    v_prev: np.ndarray | None = None  # (B, M) the target's velocity (w°(i-1) - w°(i-2))/dt (trajectories)

    @property
    def B(self) -> int:
        """B, the number of batch rows."""
        return self.rows.B

    def _generators(self):
        gens = self.memory.get("_generators")
        if gens is None:
            gens = self.memory["_generators"] = self.rows.generators(self.purpose)
        return gens

    def per_run(self, fn) -> np.ndarray:
        """fn(generator) -> array for each run, stacked and tiled to rows (B, ...): any per-run draw.

        Parameters
        ----------
        fn : callable
            fn(generator) -> array of shape (...), one run's draw.

        Returns
        -------
        numpy.ndarray
            (B, ...) the run draws, tiled to rows.
        """
        return self.rows.tile(np.stack([fn(g) for g in self._generators()]))

    def normal(self, *shape) -> np.ndarray:
        """Standard normals ``(B, *shape)``: one block per run from its input stream, tiled to rows.

        Parameters
        ----------
        *shape : int
            Shape of one run's draw.

        Returns
        -------
        numpy.ndarray
            ``(B, *shape)`` standard normals.
        """
        return self.per_run(lambda g: g.standard_normal(shape))

    def uniform(self, *shape) -> np.ndarray:
        """Uniforms on [0, 1) ``(B, *shape)``, per run as :meth:`normal`.

        Parameters
        ----------
        *shape : int
            Shape of one run's draw.

        Returns
        -------
        numpy.ndarray
            ``(B, *shape)`` uniforms on [0, 1).
        """
        return self.per_run(lambda g: g.random(shape))
