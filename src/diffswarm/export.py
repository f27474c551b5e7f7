"""Results as a MATLAB .mat file or a tidy CSV (``diffswarm export``, :func:`export`).

MATLAB (:func:`to_mat`): every data variable and coordinate is a top-level variable. A curve (a
variable over the algorithms and the iterations) is algorithms x iterations x the rest
of its dimensions in their order; every other variable keeps its dimension order. Numbers are
doubles (integers past 2^53 stay int64), names are cell arrays of strings. Structs describe the
rest: ``dims`` (each variable's dimension names, in order), ``sizes`` (each dimension's length),
``units``, ``long_names``, ``names`` (the Dataset's name of each MATLAB variable, where a name
had to change to be a MATLAB identifier) and ``attrs`` (the config TOML and the other
attributes, as strings).

CSV (:func:`to_csv`): one row per element of every variable, with the columns ``variable``, one
column per dimension of the Dataset (algorithm, iteration, run, ...; empty where the
variable has no such dimension), ``value`` and ``units``. Variables without an iteration
dimension (capture, steady states, positions, A, ...) are rows too, with an empty iteration.
The ``units`` column is text in every row, so that a reader in chunks (pandas' ``read_csv``)
never takes a stretch of it for numbers or for missing values: the dimensionless unit ("1" in
the Dataset, the CF convention) is written ``dimensionless``, and a variable without units
``unspecified`` (:func:`csv_units`).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import xarray as xr

from .core.dataset import check_writable, load
from .core.outputs import check_file, write_file
from .core.units import lookup
from .errors import ConfigError, OutputExistsError

FORMATS = ("mat", "csv")

#: MATLAB's namelengthmax
MATLAB_NAME_MAX = 63

#: the structs of the .mat file; a variable of the same name is renamed
RESERVED = ("dims", "sizes", "units", "long_names", "names", "attrs")

#: dimensions a curve is indexed by first, in this order (a static network has strategies)
CURVE_DIMS = (("algorithm",), ("iteration",))


def export(ds_or_path, path=None, to: str = "mat", force: bool = False) -> Path:
    """Write a results Dataset, or the results file at ``ds_or_path``, as MATLAB .mat
    (``to="mat"``) or tidy CSV (``to="csv"``) at ``path`` (default: the results file with .mat
    or .csv); return the path written. An existing file is replaced only with ``force``.

    Parameters
    ----------
    ds_or_path : xarray.Dataset, str or pathlib.Path
        The results, or the path of a results file.
    path : str or pathlib.Path, optional
        The output file (required for a Dataset).
    to : {"mat", "csv"}
        The format.
    force : bool
        Replace an existing file.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    return _export(ds_or_path, path, to, force, fields=("ds_or_path", "path", "to"))


def cli_export(args) -> int:
    """``diffswarm export RESULTS --to mat|csv [--out PATH] [--force]``.

    Parameters
    ----------
    args : argparse.Namespace
        ``results``, ``to``, ``out`` and ``force``.

    Returns
    -------
    int
        The exit status, 0.
    """
    _export(args.results, args.out, args.to, bool(args.force), fields=("results", "--out", "--to"))
    return 0


def _export(source, path, to, force, fields) -> Path:
    src_field, out_field, to_field = fields
    if not isinstance(to, str) or to not in FORMATS:
        raise ConfigError(to_field, f"must be one of {', '.join(FORMATS)}, got {to!r}")
    if not isinstance(force, bool):
        raise TypeError(f"export: force must be True or False, got {force!r}")
    if isinstance(source, xr.Dataset):
        ds, src = source, None
        if path is None:
            raise ConfigError(out_field, "give the output path when exporting a Dataset (there is no results file to name it after)")
    elif isinstance(source, (str, Path)):
        src = Path(source)
        ds = read_results(src, src_field)
    else:
        raise TypeError(f"export: ds_or_path must be an xarray Dataset, a str or a Path, got {type(source).__name__}")
    if path is not None and not isinstance(path, (str, Path)):
        raise TypeError(f"export: path must be a str or Path, got {type(path).__name__}")
    out = Path(path) if path is not None else src.with_suffix("." + to)
    if src is not None and out.resolve() == src.resolve():
        raise ConfigError(out_field, f"{out} is the results file itself; choose another output file")
    if out.is_dir():
        raise OutputExistsError(f"{out} is a folder, not a file")
    if path is not None and out.suffix.lower() != "." + to:
        raise ConfigError(out_field, f"a {to} export is written to a .{to} file, got {out.name!r}")
    check_file(out, out_field)
    check_writable([out], force)
    write = to_mat if to == "mat" else to_csv
    return write_file(out, lambda tmp: write(ds, tmp))


def read_results(path: Path, field: str = "results") -> xr.Dataset:
    """The Dataset of a diffswarm results file; a ConfigError naming ``field`` if the file is
    missing, unreadable as NetCDF, or not written by diffswarm.

    Parameters
    ----------
    path : pathlib.Path
        The results file (NetCDF).
    field : str
        The field named in errors.

    Returns
    -------
    xarray.Dataset
        The results.
    """
    if not path.exists():
        raise ConfigError(field, f"no results file at {path}")
    if not path.is_file():
        raise ConfigError(field, f"{path} is not a file; expected a results file (results.nc)")
    try:
        ds = load(path)
    except Exception as exc:  # noqa: BLE001  (every reader error means the same to the user)
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError(field, f"{path} is not a results file (NetCDF written by diffswarm): {reason}") from None
    if "diffswarm_version" not in ds.attrs:
        raise ConfigError(field, f"{path} is not a results file: a NetCDF file without diffswarm's attributes")
    return ds


# ----------------------------------------------------------------------------------------------
# MATLAB


def matlab_names(names) -> dict:
    """{name: a distinct MATLAB identifier}: letters, digits and underscores, starting with a
    letter, at most 63 characters, none of ``RESERVED``; unchanged where already valid.

    Parameters
    ----------
    names : iterable of str
        The Dataset's names.

    Returns
    -------
    dict
        {name: MATLAB identifier}.
    """
    out, used = {}, set(RESERVED)
    for name in names:
        base = re.sub(r"\W", "_", str(name), flags=re.ASCII)
        if not re.match(r"[A-Za-z]", base):
            base = "x" + base
        base = base[:MATLAB_NAME_MAX]
        candidate, k = base, 1
        while candidate in used:  # a clash after cleaning or cutting: number it
            k += 1
            suffix = f"_{k}"
            candidate = base[:MATLAB_NAME_MAX - len(suffix)] + suffix
        used.add(candidate)
        out[name] = candidate
    return out


def mat_order(var: xr.DataArray) -> tuple:
    """The dimension order of a variable in the .mat file: a curve's algorithm and
    iteration first, then its other dimensions in their order; any other variable as it is.

    Parameters
    ----------
    var : xarray.DataArray
        A variable of the Dataset.

    Returns
    -------
    tuple of str
        Its dimension names in .mat order.
    """
    first = [d for group in CURVE_DIMS for d in group if d in var.dims]
    if len(first) < 2 or "iteration" not in first:
        return var.dims
    return tuple(first) + tuple(d for d in var.dims if d not in first)


def _mat_value(values: np.ndarray):
    """A MATLAB-friendly array: doubles (integers and booleans that doubles hold exactly), cell
    arrays of strings for text."""
    if values.dtype.kind in "OUS":
        cells = np.empty(values.shape, dtype=object)
        for idx, v in np.ndenumerate(values):
            cells[idx] = v.decode() if isinstance(v, bytes) else str(v)
        return cells
    if values.dtype.kind in "iu" and values.size and np.abs(values.astype(float)).max() >= 2**53:
        return values.astype(np.int64)  # a run id past 2^53 would lose bits as a double
    if values.dtype.kind in "biuf":
        return values.astype(np.float64)
    return values


def _cellstr(items) -> np.ndarray:
    out = np.empty((1, len(items)), dtype=object)
    for j, s in enumerate(items):
        out[0, j] = str(s)
    return out


def to_mat(ds: xr.Dataset, path) -> None:
    """Write ``ds`` as a MATLAB (v5) file (see the module's docstring for the layout).

    Parameters
    ----------
    ds : xarray.Dataset
        The results.
    path : str or pathlib.Path
        The .mat file.
    """
    from scipy.io import savemat

    names = list(ds.data_vars) + list(ds.coords)
    mat = matlab_names(names)
    out, dims, units, long_names, original = {}, {}, {}, {}, {}
    for name in names:
        var = ds[name]
        order = mat_order(var) if name in ds.data_vars else var.dims
        m = mat[name]
        value = _mat_value(np.asarray(var.transpose(*order).values))
        if value.ndim == 1 and value.dtype == object:
            value = value.reshape(1, -1)  # a cell row, as MATLAB's {'atc', 'proposed'}
        out[m] = value
        dims[m] = _cellstr(order)
        units[m] = str(var.attrs.get("units", ""))
        long_names[m] = str(var.attrs.get("long_name", ""))
        original[m] = str(name)
    out["dims"] = dims
    out["sizes"] = {matlab_names([d])[d]: float(n) for d, n in ds.sizes.items()}
    out["units"] = units
    out["long_names"] = long_names
    out["names"] = original
    attr_names = matlab_names(ds.attrs)
    out["attrs"] = {attr_names[k]: str(v) for k, v in ds.attrs.items()}
    savemat(str(path), out, long_field_names=True, do_compression=True, oned_as="column", format="5")


# ----------------------------------------------------------------------------------------------
# CSV


def csv_columns(ds: xr.Dataset) -> list:
    """The dimension columns of the tidy CSV: point, algorithm, iteration, run
    first, then the Dataset's other dimensions in their order.

    Parameters
    ----------
    ds : xarray.Dataset
        The results.

    Returns
    -------
    list of str
        The dimension column names.
    """
    lead = [d for d in ("point", "algorithm", "iteration", "run") if d in ds.dims]
    return lead + [d for d in ds.dims if d not in lead]


#: units the CSV spells out, as the Dataset's spelling would read back as a number or as missing
CSV_UNITS = {"1": "dimensionless", "": "unspecified"}

#: cells pandas reads as missing by default (besides the empty one)
_NA_TEXT = {"#n/a", "#n/a n/a", "#na", "-1.#ind", "-1.#qnan", "-nan", "1.#ind", "1.#qnan", "<na>", "n/a", "na",
            "null", "nan", "none"}


def csv_units(units) -> str:
    """The text of the CSV's ``units`` column for a variable's ``units``: as it is, except
    that it is never empty, a number or a missing-value marker (see :data:`CSV_UNITS`).

    Parameters
    ----------
    units : str or None
        The variable's units (``attrs['units']``).

    Returns
    -------
    str
        The text written.
    """
    text = "" if units is None else str(units).strip()
    if text in CSV_UNITS:
        return CSV_UNITS[text]
    try:
        float(text)
    except ValueError:
        return f"units {text}" if text.lower() in _NA_TEXT else text
    return f"units {text}"  # a bare number would read as one


def to_csv(ds: xr.Dataset, path) -> None:
    """Write ``ds`` as a tidy CSV: one row per element of every data variable (see the module's
    docstring for the columns). Floats are written so that they read back exactly.

    Parameters
    ----------
    ds : xarray.Dataset
        The results.
    path : str or pathlib.Path
        The .csv file.
    """
    import pandas as pd

    columns = csv_columns(ds)
    clash = {"variable", "value", "units"} & set(columns)
    if clash:
        raise ConfigError("dims", f"a dimension named {sorted(clash)[0]!r} clashes with a column of the tidy CSV")
    kind = ds.attrs.get("kind", "mobile")
    first = True
    with open(path, "w", encoding="utf-8", newline="") as f:
        for name, var in ds.data_vars.items():
            units = csv_units(var.attrs.get("units") or (lookup(str(name), kind) or ("", ""))[1])
            n = var.size
            frame = {"variable": np.full(n, str(name), dtype=object)}
            grids = np.meshgrid(*[np.arange(var.sizes[d]) for d in var.dims], indexing="ij") if var.dims else []
            for d in columns:
                if d in var.dims:
                    labels = ds[d].values if d in ds.coords else np.arange(ds.sizes[d])
                    frame[d] = np.asarray(labels)[grids[var.dims.index(d)].ravel()]
                else:
                    frame[d] = np.full(n, None, dtype=object)  # written as an empty cell
            values = np.asarray(var.values).ravel()
            frame["value"] = values.astype(np.float64) if values.dtype.kind == "b" else values
            frame["units"] = np.full(n, units, dtype=object)
            pd.DataFrame(frame).to_csv(f, index=False, header=first, lineterminator="\n")
            first = False


__all__ = ["CSV_UNITS", "FORMATS", "cli_export", "csv_units", "export", "matlab_names", "read_results", "to_csv", "to_mat"]
