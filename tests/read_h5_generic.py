"""A generic HDF5 reader, as a tool that knows nothing of Spillway reads its files: every
attribute of the file and of each dataset, and each dataset's values in SI units (value x
unitSI), with the datasets that say `offset_from` added to the dataset they name. Prints one
JSON object per file given on the command line (tests/test_h5_described.cpp checks them).

usage: /usr/bin/python3 read_h5_generic.py FILE.h5 [GROUP]
"""
import json
import sys

import h5py
import numpy as np


def plain(value):
    """An HDF5 attribute value as JSON holds it."""
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def read(path, group_name):
    with h5py.File(path, "r") as f:
        group = f[group_name] if group_name else f
        out = {"attrs": {k: plain(v) for k, v in f.attrs.items()}, "group_attrs": {}, "datasets": {}}
        out["group_attrs"] = {k: plain(v) for k, v in group.attrs.items()}
        si = {}
        for name, dataset in group.items():
            if not isinstance(dataset, h5py.Dataset):
                continue
            attrs = {k: plain(v) for k, v in dataset.attrs.items()}
            out["datasets"][name] = {"attrs": attrs, "shape": list(dataset.shape)}
            # Where a dataset has no unitSI it is taken as it is.
            si[name] = dataset[()].astype("f8") * float(attrs.get("unitSI", 1.0))
        # Absolute values of offsets: what the dataset says it is relative to, broadcast per row.
        for name, info in out["datasets"].items():
            base = info["attrs"].get("offset_from")
            values = si[name] + si[base] if base else si[name]
            info["absolute_min"] = values.min(axis=0).tolist() if values.size else []
            info["absolute_max"] = values.max(axis=0).tolist() if values.size else []
            if name == "positions":
                info["absolute_first"] = values[0].tolist() if len(values) else []
        return out


if __name__ == "__main__":
    print(json.dumps(read(sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else "")))
