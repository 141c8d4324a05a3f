#!/usr/bin/env python3
"""Side-by-side history of pair runs from several output folders (e.g. the
64³ and 128³ runs of the resolution check, docs/validation.md): per case
and folder, when the two origins first touch (cross-origin touching pairs
> 0), the peak number of cross-origin touching pairs and of their
compressive force, and at t_end the number of agglomerates, the largest
agglomerate's N, Rg and coordination (from /timeseries of run.h5).

usage: python3 scripts/pair_history.py LABEL=OUT [LABEL=OUT ...] [--cases B.1,B.2]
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


def main(argv):
    cases = None
    if "--cases" in argv:
        i = argv.index("--cases")
        cases = argv[i + 1].split(",")
        argv = argv[:i] + argv[i + 2:]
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


if __name__ == "__main__":
    main(sys.argv[1:])
