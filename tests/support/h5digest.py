"""A content digest of an HDF5 recording: every dataset's dtype, shape and bytes and every attribute.

Independent of HDF5's chunk layout and compression, so it compares what a
file holds, not how it was stored; groups can be left out by name.
"""

from __future__ import annotations

import hashlib

import h5py
import numpy as np


def content_digest(path, exclude_groups: tuple[str, ...] = (), exclude_root_attrs: tuple[str, ...] = ()) -> str:
    """sha256 (hex) over the sorted datasets and attributes of ``path``, without the groups named."""
    h = hashlib.sha256()

    def attrs(obj, skip=()):
        for k in sorted(obj.attrs):
            if k not in skip:
                v = obj.attrs[k]
                h.update(f"@{k}={np.asarray(v).dtype.str}:{np.asarray(v).tolist()!r}".encode())

    with h5py.File(path, "r") as f:
        attrs(f, exclude_root_attrs)
        names: list[str] = []
        f.visit(names.append)
        for name in sorted(names):
            if name.split("/")[0] in exclude_groups:
                continue
            obj = f[name]
            h.update(f"\0{name}".encode())
            attrs(obj)
            if isinstance(obj, h5py.Dataset):
                data = np.ascontiguousarray(obj[()])
                h.update(f"{data.dtype.str}{data.shape}".encode())
                h.update(data.tobytes())
    return h.hexdigest()
