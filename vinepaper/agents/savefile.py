"""Data-only files for weights and training state: safetensors plus a JSON header, never a pickle.

A file holds a *tree* (nested dicts, lists and tuples whose leaves are tensors, numpy arrays, numbers, strings,
booleans or ``None``: a module's ``state_dict()``, an optimiser's, a few counters) and a JSON *meta* dict. The
tensors go into the safetensors body, named by their place in the tree; the rest of the tree, the meta and a
sha256 per tensor go into the safetensors header as one JSON string under ``"vinepaper"``. Reading parses that
JSON and the raw tensor bytes, checks every hash, and runs no code from the file: a crafted file can fail to
load, never act.

:func:`save` writes atomically (a crash leaves the old file or the new one, never half of one). :func:`load` refuses
SB3's zip archives (which ``cloudpickle.loads`` their ``":serialized:"`` entries) before reading them, with the way
to convert a trusted one. :mod:`vinepaper.agents.policyfile` builds the policy files on this.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch

from vinepaper.io import atomic_write

FORMAT = "vinepaper-tensors"
VERSION = 1
_MAX_HEADER = 4 * 2**20  # [bytes] a header larger than this is not one of ours (a full agent's is ~100 kB)


class SaveFileError(ValueError):
    """A file that is not a readable vinepaper tensor file (the message says what is wrong and what to do)."""


#: [bytes] the most tensor data a file may hold (a full recurrent agent with its optimisers is ~25 MB): a header
#: that asks for more is refused before anything is read or allocated.
MAX_TENSOR_BYTES = 1 * 2**30
_DTYPE_BYTES = {"F64": 8, "F32": 4, "F16": 2, "BF16": 2, "I64": 8, "I32": 4, "I16": 2, "I8": 1, "U64": 8, "U32": 4,
                "U16": 2, "U8": 1, "BOOL": 1, "F8_E4M3": 1, "F8_E5M2": 1}


def _digest(t: torch.Tensor) -> str:
    """sha256 of a tensor's bytes, read in place (no copy)."""
    return hashlib.sha256(memoryview(t.reshape(-1).view(torch.uint8).numpy())).hexdigest()


def _encode(node: Any, name: str, tensors: dict[str, torch.Tensor]) -> Any:
    if isinstance(node, torch.Tensor):
        tensors[name] = node.detach().to("cpu").contiguous().clone()
        return {"__tensor__": name}
    if isinstance(node, np.ndarray):  # kept as a tensor, given back as the same numpy array
        tensors[name] = torch.from_numpy(np.array(node, copy=True, order="C"))
        return {"__ndarray__": name}
    if isinstance(node, np.generic):
        return node.item()
    if isinstance(node, dict):
        if all(isinstance(k, str) for k in node):
            return {"__dict__": {k: _encode(v, f"{name}/{k}" if name else k, tensors) for k, v in node.items()}}
        if all(isinstance(k, int) and not isinstance(k, bool) for k in node):  # an optimiser's per-parameter state
            return {"__intdict__": [[k, _encode(v, f"{name}/{k}", tensors)] for k, v in node.items()]}
        raise TypeError(f"{name or 'the tree'}: dict keys must be all str or all int")
    if isinstance(node, list | tuple):
        items = [_encode(v, f"{name}/{i}", tensors) for i, v in enumerate(node)]
        return {"__tuple__": items} if isinstance(node, tuple) else items
    if node is None or isinstance(node, bool | int | float | str):
        return node
    raise TypeError(f"{name or 'the tree'}: cannot store a {type(node).__name__} (tensors, numbers, strings, "
                    "booleans, None, dicts, lists and tuples only)")


def _decode(node: Any, tensors: dict[str, torch.Tensor], where: str) -> Any:
    if isinstance(node, list):
        return [_decode(v, tensors, where) for v in node]
    if isinstance(node, dict):
        if len(node) != 1:
            raise SaveFileError(f"{where}: malformed tree node {sorted(node)!r}")
        (kind, value), = node.items()
        if kind in ("__tensor__", "__ndarray__"):
            if value not in tensors:
                raise SaveFileError(f"{where}: the header names a tensor {value!r} that the file does not hold")
            return tensors[value] if kind == "__tensor__" else tensors[value].numpy()
        if kind == "__dict__" and isinstance(value, dict):
            return {k: _decode(v, tensors, where) for k, v in value.items()}
        if kind == "__intdict__" and isinstance(value, list):
            try:
                return {int(k): _decode(v, tensors, where) for k, v in value}
            except (TypeError, ValueError):
                raise SaveFileError(f"{where}: malformed tree node (an int-keyed table)") from None
        if kind == "__tuple__" and isinstance(value, list):
            return tuple(_decode(v, tensors, where) for v in value)
        raise SaveFileError(f"{where}: malformed tree node {kind!r}")
    return node


def _tensor_names(node: Any):
    """Every tensor name a header's tree refers to."""
    if isinstance(node, list):
        for v in node:
            yield from _tensor_names(v)
    elif isinstance(node, dict):
        for kind, value in node.items():
            if kind in ("__tensor__", "__ndarray__") and isinstance(value, str):
                yield value
            elif kind == "__intdict__" and isinstance(value, list):
                for item in value:
                    if isinstance(item, list) and len(item) == 2:
                        yield from _tensor_names(item[1])
            else:
                yield from _tensor_names(value)


def tensor_shapes(path) -> dict[str, tuple[str, list[int]]]:
    """``{name: (dtype, shape)}`` of every tensor in a tensor file, from its safetensors header alone (nothing is
    read or allocated): what a loader checks against the network it would build before building it."""
    path = Path(path)
    read_meta(path)  # the same refusals first
    with open(path, "rb") as fh:
        n = int.from_bytes(fh.read(8), "little")
        st = json.loads(fh.read(n))
    out = {}
    for k, v in st.items():
        if k == "__metadata__":
            continue
        if not isinstance(v, dict) or not isinstance(v.get("dtype"), str) or not isinstance(v.get("shape"), list):
            raise SaveFileError(f"{path}: the header's entry for tensor {k!r} is not a dtype and a shape: the file is "
                                "corrupt or was edited")
        out[k] = (v["dtype"], list(v["shape"]))
    return out


def save(path, tree: Any, meta: dict[str, Any]) -> Path:
    """Write ``tree`` (tensors and plain values) and ``meta`` (JSON) to ``path``, atomically."""
    from safetensors.torch import save_file

    tensors: dict[str, torch.Tensor] = {}
    skeleton = _encode(tree, "", tensors)
    header = {"format": FORMAT, "version": VERSION, "meta": meta, "tree": skeleton,
              "sha256": {k: _digest(t) for k, t in tensors.items()}}
    text = json.dumps(header, sort_keys=True, allow_nan=True)
    path = Path(path)
    atomic_write(path, lambda tmp: save_file(tensors, str(tmp), metadata={"vinepaper": text}))
    return path


def _refuse_zip(path: Path) -> None:
    raise SaveFileError(
        f"{path} is a zip archive (Stable-Baselines3's format, which unpickles what it holds, so loading it can run "
        "code): vinepaper loads only its own data-only files (policy.safetensors). Convert a zip you trust with "
        "`vinepaper convert-policy --algo ALGO --trusted PATH` (vinepaper.agents.policyfile.import_sb3_zip)")


def read_meta(path) -> dict[str, Any]:
    """The header of a tensor file (format, meta, tree, hashes) without reading its tensors."""
    if not isinstance(path, str | os.PathLike):
        raise TypeError(f"expected a file path (str or Path), got {type(path).__name__}")
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such file: {path}")
    import stat

    try:
        info = path.stat()  # a symlink is followed: what it names must be a regular, readable file
    except OSError as exc:
        raise SaveFileError(f"{path}: cannot be read ({exc.strerror})") from None
    if not stat.S_ISREG(info.st_mode) or Path(os.path.realpath(path)).is_relative_to("/proc"):
        raise SaveFileError(f"{path} is not a regular file (it names {os.path.realpath(path)})")
    size = info.st_size
    try:
        return _read_header(path, size)
    except OSError as exc:
        raise SaveFileError(f"{path}: cannot be read ({exc.strerror or exc})") from None


def _read_header(path: Path, size: int) -> dict[str, Any]:
    with open(path, "rb") as fh:
        head = fh.read(8)
        if head[:4] == b"PK\x03\x04":
            _refuse_zip(path)
        if len(head) < 8:
            raise SaveFileError(f"{path} is {size} bytes, too short for a tensor file: it is truncated or not one")
        n = int.from_bytes(head, "little")
        if n > min(size - 8, _MAX_HEADER):
            raise SaveFileError(f"{path} is not a vinepaper tensor file (its header length {n} does not fit the "
                                f"file's {size} bytes): it is truncated, corrupt or of another format")
        raw = fh.read(n)
    try:
        st_header = json.loads(raw)
        header = json.loads(st_header["__metadata__"]["vinepaper"])
    except (ValueError, KeyError, TypeError, RecursionError):
        raise SaveFileError(f"{path} is not a vinepaper tensor file (no 'vinepaper' header): write it with "
                            "vinepaper.agents.savefile.save or convert it (vinepaper convert-policy)") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise SaveFileError(f"{path} is not a vinepaper tensor file (format {header.get('format')!r})"
                            if isinstance(header, dict) else f"{path}: malformed header")
    if header.get("version") != VERSION:
        raise SaveFileError(f"{path} is version {header.get('version')!r} of the format; this vinepaper reads "
                            f"version {VERSION}: upgrade vinepaper, or re-save the file with this one")
    if not isinstance(header.get("meta"), dict) or not isinstance(header.get("sha256"), dict):
        raise SaveFileError(f"{path}: malformed header (meta or sha256 missing)")
    return header


def load(path, device: str = "cpu") -> tuple[Any, dict[str, Any]]:
    """``(tree, meta)`` from a file :func:`save` wrote; every tensor's sha256 checked. Nothing is unpickled."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    path = Path(path)
    header = read_meta(path)
    shapes = tensor_shapes(path)
    total = 0
    for name, (dtype, shape) in shapes.items():
        if dtype not in _DTYPE_BYTES or not all(isinstance(d, int) and d >= 0 for d in shape):
            raise SaveFileError(f"{path}: tensor {name!r} has an unknown dtype or shape ({dtype}, {shape})")
        total += _DTYPE_BYTES[dtype] * int(np.prod(shape, dtype=np.float64))
    if total > MAX_TENSOR_BYTES:
        raise SaveFileError(f"{path}: its header asks for {total / 2**30:.1f} GiB of tensors, more than any vinepaper "
                            f"file holds ({MAX_TENSOR_BYTES / 2**30:.0f} GiB); not read")
    try:
        tensors = load_file(str(path), device="cpu")
    except (SafetensorError, OSError, ValueError) as exc:
        raise SaveFileError(f"{path}: unreadable tensor data ({exc}): the file is truncated or corrupt") from None
    want = header["sha256"]
    if set(tensors) != set(want):
        missing, extra = sorted(set(want) - set(tensors)), sorted(set(tensors) - set(want))
        raise SaveFileError(f"{path}: the tensors do not match the header (missing {missing[:3]}, extra {extra[:3]})")
    used = set(_tensor_names(header["tree"]))
    if used != set(tensors):
        raise SaveFileError(f"{path}: the file holds tensors its tree does not use ({sorted(set(tensors) - used)[:3]})"
                            " or names tensors it does not hold: it was edited")
    for k, t in tensors.items():
        if _digest(t) != want[k]:
            raise SaveFileError(f"{path}: tensor {k!r} fails its sha256 check: the file is corrupt or was edited")
    if device != "cpu":
        tensors = {k: t.to(device) for k, t in tensors.items()}
    return _decode(header["tree"], tensors, str(path)), header["meta"]
