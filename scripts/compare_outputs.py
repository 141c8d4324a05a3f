#!/usr/bin/env python3
"""Compare two output trees of agglo (say `make smoke` of two builds) for
equal content: the check behind "outputs byte-identical before and after a
refactoring" when the files themselves cannot be (they record the build's
git revision, the output directory and wall times).

    python3 scripts/compare_outputs.py OLD_DIR NEW_DIR

HDF5 files: every group, dataset and attribute must be present in both and
equal bit for bit, except the `version` attribute (the build) and strings
that differ only by the two directories' paths. Other files: equal after
replacing each tree's path by a placeholder, except `timing.json` and the
reports (`report.md`, `report.html`: wall times and dates), which are skipped;
case summaries (`summaries/*.json`) are compared without their `revision`
(the build) and `config_digest` (a digest of the recorded paths).
Prints each difference (for float datasets also the largest difference
relative to the largest value, to tell round-off from a change); exit
status 0 when there is none, 1 otherwise, 2 on bad arguments. Needs h5py and numpy (`pip install h5py numpy`).
"""
import os
import sys

SKIPPED = {"timing.json", "report.md", "report.html"}


def objects(f):
    out = {"/": f}
    f.visititems(lambda name, obj: out.__setitem__(name, obj))
    return out


def same_value(a, b, old, new):
    import numpy as np

    if isinstance(a, bytes):
        a = a.decode("utf-8", "replace")
    if isinstance(b, bytes):
        b = b.decode("utf-8", "replace")
    if isinstance(a, str) or isinstance(b, str):
        return str(a).replace(old, "@") == str(b).replace(new, "@")
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype.kind in "OSU" or b.dtype.kind in "OSU":
        return [str(x).replace(old, "@") for x in a.ravel()] == [str(x).replace(new, "@") for x in b.ravel()]
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def size_of_difference(a, b):
    """For float arrays of one shape: the largest difference relative to
    the largest magnitude (how far from round-off a difference is)."""
    import numpy as np

    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype.kind != "f" or b.dtype.kind != "f" or a.size == 0:
        return ""
    scale = float(np.nanmax(np.abs(a))) if np.isfinite(a).any() else 0.0
    d = np.abs(a.astype(float) - b.astype(float))
    worst = float(np.nanmax(d)) if np.isfinite(d).any() else float("nan")
    return f" (largest difference {worst:.3g}, {worst / scale:.3g} of the largest value)" if scale > 0 else f" (largest difference {worst:.3g})"


def compare_h5(pa, pb, old, new):
    import h5py

    diffs = []
    with h5py.File(pa, "r") as fa, h5py.File(pb, "r") as fb:
        A, B = objects(fa), objects(fb)
        for name in sorted(set(A) ^ set(B)):
            diffs.append(f"{name}: only in {'the first' if name in A else 'the second'}")
        for name in sorted(set(A) & set(B)):
            oa, ob = A[name], B[name]
            for at in sorted(set(oa.attrs) | set(ob.attrs)):
                if at == "version":
                    continue
                if at not in oa.attrs or at not in ob.attrs:
                    diffs.append(f"{name} attribute {at}: in one file only")
                elif not same_value(oa.attrs[at], ob.attrs[at], old, new):
                    diffs.append(f"{name} attribute {at}: {str(oa.attrs[at])[:80]!r} vs {str(ob.attrs[at])[:80]!r}")
            if isinstance(oa, h5py.Dataset) != isinstance(ob, h5py.Dataset):
                diffs.append(f"{name}: a dataset in one file only")
            elif isinstance(oa, h5py.Dataset) and not same_value(oa[()], ob[()], old, new):
                diffs.append(f"{name}: data differ{size_of_difference(oa[()], ob[()])}")
    return diffs


def compare_summaries(pa, pb, old, new):
    import json

    def load(path, root):
        with open(path) as f:
            v = json.loads(f.read().replace(root, "@"))
        for key in ("revision", "config_digest"):
            v.pop(key, None)
        return v

    a, b = load(pa, old), load(pb, new)
    return [] if a == b else [f"summary differs in {sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))}"]


def main(argv):
    if len(argv) == 2 and argv[1] in ("-h", "--help"):
        print(__doc__.strip())
        return 0
    if len(argv) != 3 or not all(os.path.isdir(d) for d in argv[1:]):
        print("usage: python3 scripts/compare_outputs.py OLD_DIR NEW_DIR (two output directories)", file=sys.stderr)
        return 2
    old, new = (os.path.abspath(d) for d in argv[1:])
    files = lambda root: {os.path.relpath(os.path.join(d, f), root) for d, _, fs in os.walk(root) for f in fs}
    fa, fb = files(old), files(new)
    bad = 0
    for rel in sorted(fa ^ fb):
        print(f"{rel}: only in {old if rel in fa else new}")
        bad += 1
    compared = 0
    for rel in sorted(fa & fb):
        if os.path.basename(rel) in SKIPPED:
            continue
        pa, pb = os.path.join(old, rel), os.path.join(new, rel)
        compared += 1
        if rel.endswith(".h5"):
            diffs = compare_h5(pa, pb, old, new)
        elif rel.endswith(".json") and os.path.basename(os.path.dirname(rel)) == "summaries":
            diffs = compare_summaries(pa, pb, old, new)
        else:
            with open(pa, "rb") as a, open(pb, "rb") as b:
                da, db = a.read(), b.read()
            diffs = [] if da.replace(old.encode(), b"@") == db.replace(new.encode(), b"@") else ["content differs"]
        for d in diffs:
            print(f"{rel}: {d}")
        bad += bool(diffs)
    print(f"{compared} files compared ({', '.join(sorted(SKIPPED))} skipped): {bad} differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
