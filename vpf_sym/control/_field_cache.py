"""Disk cache of built band fields (private; the in-memory cache is ``bands.FIELD_CACHE``).

Harmonic fields cost BEM solves: seconds in 2-D/3-D, 0.5-4 min at N = 5, minutes at N = 6.
:func:`load` and :func:`store` keep them across processes in one folder:

* ``$VPF_CACHE_DIR`` if set (``off``, ``0``, ``none`` or empty: no disk cache), else
  ``$XDG_CACHE_HOME/vpf_sym/fields``, else ``~/.cache/vpf_sym/fields``.
* File name ``<shape>-<dim>d-<digest>.pkl``; the digest (SHA-256) covers the field's cache
  key (geometry, band, ``inner``, field kind: ``bands._key``) and a code fingerprint
  (:func:`fingerprint`): :data:`FORMAT`, the package version, the source text of every module
  that takes part in a build (``vpf_sym.bem``; ``vpf_sym.control`` but the modules that only
  use built fields: controller, gains, partition, twins, export), the current values of their
  upper-case module constants (numbers, strings, tuples, dicts and small arrays: build
  parameters such as ``_spatial_nd.SPARSE``, also when a caller changed them at run time;
  lists are left out, they are counters). Any code or parameter change therefore misses; old
  files stay until ``vpf cache clear``. A field is stored only when ``bands`` builds with its
  own functions (:data:`BUILDERS`): a stand-in builder that a test or benchmark patches in
  never writes its field under the real key.
* A file holds two pickles: a small header (format, key, fingerprint, class, build time; read
  alone by ``vpf cache info``) and the field without its per-process caches. Writes go to a
  temporary file in the same folder, then ``os.replace`` (atomic): a reader sees the old file
  or the complete new one. A file that does not unpickle, or whose header does not match the
  request (a stale or foreign file), is deleted and the field rebuilt with a
  :class:`FieldCacheWarning`: it is never used. Cache I/O errors (a read-only folder, a full
  disk) only warn; the build goes on.

Only fields that cost a BEM build are stored (the radial and distance-based fields are
closed forms). Pickle runs code on load: the folder must be the user's own (as any cache
under ``~/.cache``). The test suite sets ``VPF_CACHE_DIR=off`` (``tests/conftest.py``) so no
test depends on a warm cache; the cache tests use temporary folders.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib
import os
import pickle
import pkgutil
import re
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from vpf_sym._version import __version__

__all__ = ["ENV", "FORMAT", "FieldCacheWarning", "cache_dir", "entries", "fingerprint",
           "load", "path_for", "store"]

ENV = "VPF_CACHE_DIR"
OFF = ("off", "0", "none", "")  # values of VPF_CACHE_DIR that disable the disk cache
FORMAT = 1  # file layout version (header + field pickles); bump on an incompatible change
SUFFIX = ".pkl"
BUILDERS = {  # the functions bands.py builds with: fields from any other one are not stored
    "_build": "vpf_sym.control.bands._build",
    "build_planar_field": "vpf_sym.control._planar.build_planar_field",
    "build_spatial_field": "vpf_sym.control._spatial.build_spatial_field",
    "build_nd_field": "vpf_sym.control._spatial_nd.build_nd_field",
}
# control modules that take no part in a field build (they run on the built field: the
# controller, gains, partition/LAC, twins, export, the compiled sampler): their code and
# constants are not in the fingerprint, so editing them keeps the cached fields
_SKIP = re.compile(r"^(_sx_|symbolic$|_field_cache$|_export$|_lean_export$|_jit_orthant$|"
                   r"_orthant_kernel$|controller$|gains$|partition$|steering$|check$|pd$|_pointwise$|"
                   r"_rollout$|_ik$)")
_CONST = re.compile(r"^[A-Z][A-Z0-9_]*$")


class FieldCacheWarning(UserWarning):
    """A disk-cache file was unusable (corrupt or stale: rebuilt) or could not be written."""


def cache_dir() -> Path | None:
    """The cache folder, or None when ``VPF_CACHE_DIR`` disables the disk cache."""
    env = os.environ.get(ENV)
    if env is not None:
        return None if env.strip().lower() in OFF else Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "vpf_sym" / "fields"


def _modules() -> list:
    """The modules whose code and constants define a build (sorted, imported)."""
    out = []
    for pkg_name in ("vpf_sym.bem", "vpf_sym.control"):
        pkg = importlib.import_module(pkg_name)
        out.append(pkg)
        for info in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda m: m.name):
            if not _SKIP.match(info.name):
                out.append(importlib.import_module(f"{pkg_name}.{info.name}"))
    return out


@functools.lru_cache(maxsize=1)
def _source_digest() -> str:
    h = hashlib.sha256()
    for mod in _modules():
        path = getattr(mod, "__file__", None)
        h.update(mod.__name__.encode())
        if path:
            h.update(Path(path).read_bytes())
    return h.hexdigest()


def _plain(v):
    """A stable ``repr``-able form of a simple constant, or None (not a parameter)."""
    if v is None or isinstance(v, bool | int | float | str):
        return ("v", v)
    if isinstance(v, np.integer | np.floating):
        return ("v", v.item())
    if isinstance(v, np.ndarray) and v.size <= 64:
        return ("ndarray", v.dtype.str, v.shape, v.tolist())
    if isinstance(v, tuple):  # not lists: module-level lists are counters (_planar.SOLVES)
        items = [_plain(x) for x in v]
        return None if any(x is None for x in items) else ("tuple", tuple(items))
    if isinstance(v, dict):  # an empty dict is left out: it may be a registry (FIELD_CACHE)
        if not v:
            return None
        pairs = [(repr(k), _plain(x)) for k, x in v.items()]
        return None if any(x is None for _, x in pairs) else ("dict", tuple(sorted(pairs)))
    return None


def _constants() -> str:
    """Current upper-case simple constants of the build modules (run-time values)."""
    parts = []
    for mod in _modules():
        for name in sorted(vars(mod)):
            if _CONST.match(name):
                val = _plain(vars(mod)[name])
                if val is not None:
                    parts.append(f"{mod.__name__}.{name}={val!r}")
    return "\n".join(parts)


def _genuine() -> bool:
    """``bands`` builds with its own functions (not a test's or benchmark's stand-in)."""
    from vpf_sym.control import bands

    return all(f"{getattr(fn, '__module__', '')}.{getattr(fn, '__qualname__', '')}" == want
               for fn, want in ((getattr(bands, n, None), w) for n, w in BUILDERS.items()))


def fingerprint() -> str:
    """SHA-256 of everything besides the key that decides a built field (module docstring)."""
    h = hashlib.sha256()
    for part in (f"format={FORMAT}", f"version={__version__}", _source_digest(), _constants()):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()


def _never_stored(key: tuple) -> bool:
    """Keys of closed-form fields (balls; ``fields = "distance"``): no disk lookup at all."""
    return key[0] == "ball" or key[-1] == "distance"


def _cacheable(fld) -> bool:
    from vpf_sym.control.fields import OffsetBandField, RadialBandField

    return dataclasses.is_dataclass(fld) and not isinstance(fld, RadialBandField
                                                              | OffsetBandField)


def path_for(key: tuple, folder: Path | None = None, fp: str | None = None) -> Path | None:
    """File of the field with cache key ``key`` (None when the disk cache is off)."""
    folder = cache_dir() if folder is None else folder
    if folder is None:
        return None
    fp = fingerprint() if fp is None else fp
    digest = hashlib.sha256(f"{key!r}\0{fp}".encode()).hexdigest()[:32]
    shape = re.sub(r"[^a-z0-9]", "", str(key[0]).lower()) or "field"
    dim = key[1] if len(key) > 1 and isinstance(key[1], int) else 0
    return folder / f"{shape}-{dim}d-{digest}{SUFFIX}"


def _discard(path: Path, why: str) -> None:
    warnings.warn(f"field cache: {why}: '{path}' deleted, the field is rebuilt",
                  FieldCacheWarning, stacklevel=3)
    try:
        path.unlink()
    except OSError:
        pass


def load(key: tuple):
    """The cached field of ``key``, or None (off, missing, or unusable: deleted, warned)."""
    if _never_stored(key):
        return None
    fp = fingerprint() if cache_dir() is not None else ""
    path = path_for(key, fp=fp)
    if path is None or not path.is_file():
        return None
    try:
        with open(path, "rb") as fh:
            head = pickle.load(fh)
            fld = pickle.load(fh)
    except Exception as e:  # noqa: BLE001 - any unpickling failure means: do not trust it
        _discard(path, f"unreadable file ({type(e).__name__}: {e})")
        return None
    want = {"format": FORMAT, "key": repr(key), "fingerprint": fp}
    if not isinstance(head, dict) or any(head.get(k) != v for k, v in want.items()) \
            or not _cacheable(fld) or getattr(fld, "key", None) != key:
        _discard(path, "stale or foreign file (header does not match the field asked for)")
        return None
    return fld


def _strip(fld):
    """A shallow copy without the lazily filled per-process caches (private ``__dict__``
    entries that are not dataclass fields, e.g. the packed kernel arguments)."""
    clone = object.__new__(type(fld))
    names = {f.name for f in dataclasses.fields(fld)}
    vars(clone).update({k: v for k, v in vars(fld).items()
                        if k in names or not k.startswith("_")})
    return clone


def store(key: tuple, fld, seconds: float | None = None) -> Path | None:
    """Write ``fld`` (cache key ``key``) atomically; return its file, or None (off, a field
    not worth storing, a stand-in builder in ``bands``, or an I/O error: warned)."""
    if not _cacheable(fld) or _never_stored(key) or not _genuine():
        return None
    fp = fingerprint() if cache_dir() is not None else ""
    path = path_for(key, fp=fp)
    if path is None:
        return None
    head = {"format": FORMAT, "key": repr(key), "fingerprint": fp, "class": type(fld).__name__,
            "version": __version__, "created": time.time(), "build_seconds": seconds}
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile("wb", dir=path.parent, prefix=".tmp-", suffix=SUFFIX,
                                         delete=False) as fh:
            tmp = Path(fh.name)
            pickle.dump(head, fh, protocol=pickle.HIGHEST_PROTOCOL)
            pickle.dump(_strip(fld), fh, protocol=pickle.HIGHEST_PROTOCOL)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        return path
    except (OSError, pickle.PicklingError, TypeError, AttributeError) as e:
        warnings.warn(f"field cache: could not write '{path}' ({type(e).__name__}: {e}); "
                      f"set {ENV}=off to skip the disk cache", FieldCacheWarning, stacklevel=2)
        if tmp is not None:
            try:
                tmp.unlink()
            except OSError:
                pass
        return None


def entries(folder: Path | None = None) -> list[tuple[Path, dict | None]]:
    """``(file, header or None if unreadable)`` of every cache file in ``folder`` (default:
    :func:`cache_dir`), sorted by name; leftover temporary files have header None."""
    folder = cache_dir() if folder is None else folder
    if folder is None or not folder.is_dir():
        return []
    out: list[tuple[Path, dict | None]] = []
    files = sorted(p for p in folder.glob(f"*{SUFFIX}") if not p.name.startswith("."))
    for p in files + sorted(folder.glob(f".tmp-*{SUFFIX}")):
        head = None
        if not p.name.startswith(".tmp-"):
            try:
                with open(p, "rb") as fh:
                    got = pickle.load(fh)
                head = got if isinstance(got, dict) else None
            except Exception:  # noqa: BLE001 - reported as unreadable
                head = None
        out.append((p, head))
    return out
