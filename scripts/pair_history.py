#!/usr/bin/env python3
"""Side-by-side history of pair runs from several output folders (e.g. the
64³ and 128³ runs of the resolution check, docs/validation.md): per case
and folder, when the two origins first touch (cross-origin touching pairs
> 0), the peak number of cross-origin touching pairs and of their
compressive force, and at t_end the number of agglomerates, the largest
agglomerate's N, Rg and coordination (from /timeseries of run.h5).
With --separation EVERY, a second table: the distance between the two
origins' centroids (particles by origin, whichever agglomerate they are
in; minimal image along the periodic x and z of docs/methods.md §4's (−2, 2)³
box) at the particle snapshots every EVERY time units — where two
resolutions' runs of a case part ways.

usage: python3 scripts/pair_history.py LABEL=OUT [LABEL=OUT ...] [--cases B.1,B.2] [--separation 2]
"""
import sys
import h5py
import numpy as np


def columns(ds):
    return {c: i for i, c in enumerate(ds.attrs["columns"].split(","))}


def history(path):
    with h5py.File(path, "r") as f:
        ts = f["timeseries"]
        p, pc = ts["pair"][:], columns(ts["pair"])
        g, gc = ts["global"][:], columns(ts["global"])
        a, ac = ts["agglomerates"][:], columns(ts["agglomerates"])
    t, cross = p[:, pc["time"]], p[:, pc["cross_pairs"]]
    touch = t[np.argmax(cross > 0)] if (cross > 0).any() else None
    t_end = a[:, ac["time"]].max()
    last = a[a[:, ac["time"]] == t_end]
    big = last[np.argmax(last[:, ac["N"]])]
    return {
        "touch": touch,
        "cross_max": cross.max(),
        "force_max": p[:, pc["compressive_force"]].max(),
        "t_end": t_end,
        "aggs": int(g[-1, gc["agglomerates"]]),
        "N": int(big[ac["N"]]),
        "Rg": big[ac["Rg"]],
        "coord": big[ac["coordination"]],
    }


BOX = 4.0  # docs/methods.md §4: (−2, 2)³, periodic in x and z


def minimal_image(d):
    """Separations (rows) folded to the nearest image along the periodic x and z."""
    d = np.array(d, dtype=float)
    for a in (0, 2):
        d[..., a] -= BOX * np.round(d[..., a] / BOX)
    return d


def origin_separation(path, every):
    """(time, distance between the centroids of origin 0 and origin 1) at snapshots every `every`."""
    def centroid(x):
        return x[0] + minimal_image(x - x[0]).mean(0)
    out = []
    with h5py.File(path, "r") as f:
        snaps = f["snapshots"]
        for k in sorted(snaps.keys()):
            g = snaps[k]
            t = float(g.attrs["time"])
            if abs(t / every - round(t / every)) > 1e-6:
                continue
            x, o = g["position"][:], g["origin"][:]
            d = minimal_image(centroid(x[o == 1]) - centroid(x[o == 0]))
            out.append((t, float(np.linalg.norm(d))))
    return out


def take_option(argv, name):
    """The value after `name` in argv (None when absent) and argv without the two."""
    if name not in argv:
        return None, argv
    i = argv.index(name)
    if i + 1 >= len(argv):
        sys.exit(f"{name}: expected a value\n\n{__doc__}")
    return argv[i + 1], argv[:i] + argv[i + 2:]


def main(argv):
    every, argv = take_option(argv, "--separation")
    every = None if every is None else float(every)
    cases, argv = take_option(argv, "--cases")
    cases = None if cases is None else cases.split(",")
    runs = [a.split("=", 1) for a in argv]
    if not runs or any(len(r) != 2 for r in runs):
        sys.exit(__doc__)
    if cases is None:
        import os
        cases = sorted({c for _, out in runs for c in os.listdir(f"{out}/cases") if c.startswith("B.")}, key=lambda c: int(c[2:]))
    print("| case | run | first touch t | peak cross-origin pairs | peak compressive force | agglomerates at t_end | largest: N, Rg, coordination |")
    print("|---|---|---|---|---|---|---|")
    for c in cases:
        for label, out in runs:
            try:
                h = history(f"{out}/cases/{c}/run.h5")
            except (OSError, KeyError):
                print(f"| {c} | {label} | no run | | | | |")
                continue
            touch = "never" if h["touch"] is None else f"{h['touch']:.1f}"
            print(f"| {c} | {label} | {touch} | {h['cross_max']:.0f} | {h['force_max']:.3g} | {h['aggs']} (t = {h['t_end']:.1f}) | {h['N']}, {h['Rg']:.4f}, {h['coord']:.2f} |")
    if every is None:
        return
    rows = {}
    for c in cases:
        for label, out in runs:
            try:
                rows[(c, label)] = origin_separation(f"{out}/cases/{c}/run.h5", every)
            except (OSError, KeyError):
                rows[(c, label)] = None
    times = sorted({t for r in rows.values() if r for t, _ in r})
    if not times:
        return
    print()
    print("| case | run | " + " | ".join(f"t = {t:g}" for t in times) + " |")
    print("|---|---|" + "---|" * len(times))
    for (c, label), r in rows.items():
        if r is None:
            print(f"| {c} | {label} | no run |" + " |" * (len(times) - 1))
            continue
        d = dict(r)
        print(f"| {c} | {label} | " + " | ".join(f"{d[t]:.3f}" if t in d else "" for t in times) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
