#!/usr/bin/env python3
"""How a piece of an agglomerate stays on or leaves it, run by run: the
piece is the smallest agglomerate at the end of the first run; for every
snapshot of every run (same agglomerate file, so the same particles),
the number of agglomerates, the contacts between the piece and the rest
(centre distance below 1.002 d) and the smallest surface gap between them
in units of d (negative: an overlap).

    python3 scripts/piece_contacts.py LABEL=RUN.h5 [LABEL=RUN.h5 ...]

e.g. `python3 scripts/piece_contacts.py "E=validation64-out/cases/A.1/run.h5"
"4E=young-four-64-out/cases/A.1/run.h5"` (A.1's piece of 72 that G1 holds by
two contacts). Needs h5py and numpy.
"""
import sys

import h5py
import numpy as np

TOUCH = 1.002


def snapshots(path):
    with h5py.File(path, "r") as f:
        s = f["snapshots"]
        out = []
        for k in sorted(s):
            g = s[k]
            out.append((float(g.attrs.get("time", np.nan)), g["position"][()], g["agglomerate"][()], g["radius"][()]))
        return out


def main(argv):
    if len(argv) < 2 or argv[1] in ("-h", "--help") or any("=" not in a for a in argv[1:]):
        print(__doc__.strip())
        return 0 if len(argv) > 1 and argv[1] in ("-h", "--help") else 2
    runs = [(a.split("=", 1)[0], snapshots(a.split("=", 1)[1])) for a in argv[1:]]
    _, x, ag, r = runs[0][1][-1]
    ids, counts = np.unique(ag, return_counts=True)
    if len(ids) < 2:
        print(f"{runs[0][0]}: one agglomerate at the end, no piece to follow", file=sys.stderr)
        return 1
    piece = ag == ids[np.argmin(counts)]
    print(f"piece: the {int(piece.sum())} particles of the smallest of {len(ids)} agglomerates at the end of {runs[0][0]} (sizes {sorted(counts.tolist(), reverse=True)})")
    for label, snaps in runs:
        print(f"{label}:\n  {'t':>5}  agglomerates  contacts piece–rest  smallest gap / d")
        for t, x, ag, r in snaps:
            d = 2.0 * r.max()
            dist = np.sqrt(((x[piece][:, None, :] - x[~piece][None, :, :]) ** 2).sum(-1))
            print(f"  {t:5.1f}  {len(np.unique(ag)):12d}  {int((dist < TOUCH * d).sum()):19d}  {dist.min() / d - 1.0:16.5f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
