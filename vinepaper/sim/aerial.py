"""The paper's aerial map as a file: where it comes from (the authors' repository at a pinned commit, its sha256
checked), fetching it once, and choosing the map of a run (``"auto"``, ``"aerial"`` or ``"synthetic"``).

Nothing here changes a number: the map a result was computed on is recorded by its sha256, so this module is not
among the closed-loop protocol's inputs (:data:`vinepaper.experiments.steps.STEPS`) and editing it makes no result
out of date. The grids themselves are read by :mod:`.passability`; synthetic vineyards are in :mod:`.terrain`.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from vinepaper import paths
from vinepaper.sim.passability import MapError, PassabilityMap, load_passability

#: The paper's aerial map in the authors' public repository at a pinned commit (docs/model.md#aerial-map).
AERIAL_MAP_COMMIT = "3eb9925026bf11d6c6be4a71158016930e23396a"
AERIAL_MAP_URL = f"https://raw.githubusercontent.com/XVendelin/diplomovka/{AERIAL_MAP_COMMIT}/image.jpg"
AERIAL_MAP_SHA256 = "f303e4a8987db6daa431c90651d25f6133206611b2f59593d761fbee161cf8de"
AERIAL_MAP_SHAPE = (882, 1600)


class AerialMapUnavailable(RuntimeError):
    """The aerial map is neither available locally nor downloadable; ``cause``: the download's own error, if one
    was tried."""

    cause: BaseException | None = None


def sha256_of(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def fetch_aerial_map(
    path: str | os.PathLike | None = None,
    *,
    url: str = AERIAL_MAP_URL,
    sha256: str = AERIAL_MAP_SHA256,
    cache: str | os.PathLike = paths.AERIAL_MAP_CACHE,
    timeout: float = 15.0,
) -> Path:
    """The path of a verified local copy of the paper's aerial map, downloading it once if needed.

    Looks in order at ``path``, ``$VINEPAPER_AERIAL_MAP`` and ``cache`` (``data/vineyard_passability.jpg``);
    otherwise downloads ``url`` (the authors' repository at a pinned commit) into ``cache`` with pooch, checking
    the sha256.

    :raises AerialMapUnavailable: when no local copy exists and the download fails (offline, say); the message
        says where to put the file. Its traceback is its own: the download's error (requests' and urllib3's chain)
        is named in the message and kept as its ``cause`` attribute, not printed.
    :raises MapError: when a local copy's sha256 does not match.
    """
    import pooch

    candidates = [Path(p) for p in (path, os.environ.get(paths.AERIAL_MAP_ENV), cache) if p]
    for cand in candidates[:-1]:
        if not cand.exists():
            raise AerialMapUnavailable(
                f"aerial map {str(cand)!r} does not exist: point ${paths.AERIAL_MAP_ENV} (or path=...) at the map "
                f"file, or unset it to use {cache} (downloaded with its sha256 checked)")
    for cand in candidates:
        if cand.exists():
            digest = sha256_of(cand)
            if digest != sha256:
                raise MapError(
                    f"{cand}: sha256 {digest} does not match the paper's aerial map ({sha256}); "
                    "delete it and fetch again, or point to the right file"
                )
            return cand
    cache = Path(cache)
    try:
        fetched = pooch.retrieve(
            url,
            known_hash=f"sha256:{sha256}",
            fname=cache.name,
            path=cache.parent,
            downloader=pooch.HTTPDownloader(timeout=timeout, progressbar=False),
        )
    except ValueError as exc:  # pooch: a hash mismatch, or a URL it cannot fetch (an unknown scheme, say)
        if "hash" in str(exc).lower() and "match" in str(exc).lower():
            raise MapError(f"downloaded aerial map failed its sha256 check: {exc}") from exc
        raise _unavailable(
            f"could not download the aerial map from {url!r}: {exc}.\nCopy the file (sha256 {sha256}) to {cache}, "
            f"or set ${paths.AERIAL_MAP_ENV} to a local copy.", exc) from None
    except Exception as exc:  # requests: connection refused, DNS failure, timeout, HTTP errors
        raise _unavailable(
            f"could not download the aerial map from {url} ({type(exc).__name__}: {exc}).\n"
            f"Offline? Copy the file (sha256 {sha256}) to {cache}, or set ${paths.AERIAL_MAP_ENV} "
            "(or pass path=...) to a local copy. Without it, vinepaper runs on a synthetic vineyard.", exc
        ) from None  # one readable error, not the network stack's chain
    return Path(fetched)


def _unavailable(message: str, cause: BaseException) -> AerialMapUnavailable:
    err = AerialMapUnavailable(message)
    err.cause = cause  # the download's own error, for debugging (its chain is not printed)
    return err


def load_aerial_map(path: str | os.PathLike | None = None) -> PassabilityMap:
    """Load the paper's 1600 x 882 aerial map (see :func:`fetch_aerial_map` for where it is looked for)."""
    return load_passability(fetch_aerial_map(path))


#: What a ``map`` argument may name, everywhere (env, notebooks, training, the pipeline).
MAP_CHOICES = ("auto", "aerial", "synthetic")


def resolve_map(prefer: str = "auto", *, download: bool = False, log=None) -> str:
    """The one map resolver: ``"aerial"`` or ``"synthetic"`` for a ``map`` argument of :data:`MAP_CHOICES`.

    ``"synthetic"`` stays synthetic. ``"aerial"`` and ``"auto"`` are aerial when a local copy exists
    (``$VINEPAPER_AERIAL_MAP`` or ``data/``); otherwise, with ``download``, :func:`fetch_aerial_map` is tried.
    Failing that, ``"aerial"`` is an error (raised here when downloading, else by the loader) and ``"auto"``
    falls back to synthetic, saying why through ``log`` (default: a warning).

    :raises ValueError: on a name that is not in :data:`MAP_CHOICES`.
    """
    if prefer not in MAP_CHOICES:
        raise ValueError(f"unknown map {prefer!r}: use one of {', '.join(MAP_CHOICES)}")
    if prefer == "synthetic":
        return "synthetic"
    local = paths.aerial_map_path()
    if local is not None and local.exists():
        return "aerial"
    why = (f"the aerial map is not available (set ${paths.AERIAL_MAP_ENV} or run "
           "vinepaper.sim.aerial.fetch_aerial_map())")
    if download:
        try:
            path = fetch_aerial_map()
        except (AerialMapUnavailable, MapError) as exc:
            if prefer == "aerial":
                raise
            why = str(exc)
        else:
            if log is not None:
                log(f"aerial map: {path}")
            return "aerial"
    if prefer == "aerial":
        return "aerial"  # the loader raises, saying where to put the file
    if log is None:
        import warnings

        warnings.warn(f"{why}; using a synthetic vineyard", stacklevel=2)
    else:
        log(f"NOTE: {why}\nNOTE: every notebook and figure of this run uses a SYNTHETIC vineyard instead.")
    return "synthetic"
