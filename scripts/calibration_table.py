"""Side-by-side outcome table of several campaigns of the same cases at
different stage-2 materials (the docs/methods.md §1.3 sensitivity, issue #16 item 7,
and the stage-2 calibration on the study's G1/G3 cases, issue #19).

Usage: python3 scripts/calibration_table.py LABEL=OUT [LABEL=OUT ...]

Each OUT is a campaign's output directory after `pipeline postproc --config
CONFIG.json` (it reads OUT/results/compare.json). Prints a Markdown table:
one row per case that has a published outcome, one column per campaign
(outcome, sizes, lone count, captured counts), and per campaign the number
of matching outcomes — over all its finished cases, and over the cases
every campaign finished (the fair comparison).
"""
import json
import os
import sys

SHORT = {"merger": "M", "bounce": "B", "fragmentation": "F"}


def load(out):
    path = os.path.join(out, "results", "compare.json")
    try:
        data = json.load(open(path))
    except FileNotFoundError:
        sys.exit(f"{path}: not found (run `pipeline postproc --config CONFIG.json` for that campaign first)")
    except json.JSONDecodeError as e:
        sys.exit(f"{path}: not JSON ({e})")
    if "pairs" not in data:
        sys.exit(f"{path}: no 'pairs' array (expected the output of `postproc compare`)")
    return {p["case"]: p for p in data["pairs"]}, {p["case"]: p for p in data.get("singles", [])}


def cell(p):
    if p is None or p.get("computed") is None:
        return "—"
    sizes = " + ".join(str(s) for s in p["computed_sizes"])
    extra = []
    if p.get("lone"):
        extra.append(f"{p['lone']} lone")
    cap = [p.get("captured_from_0"), p.get("captured_from_1")]
    if any(c for c in cap if c):
        extra.append(f"captured {cap[0] or 0}/{cap[1] or 0}")
    if p.get("merged"):
        extra.append("one agglomerate " + ", ".join(f"{a:.1f}–{b:.1f}" for a, b in p["merged"]))
    mark = " ✓" if p.get("matches") else ""
    return f"{SHORT.get(p['computed'], p['computed'])} {sizes}{' (' + ', '.join(extra) + ')' if extra else ''}{mark}"


def main():
    args = sys.argv[1:]
    if not args or any("=" not in a for a in args):
        sys.exit(__doc__)
    # The last '=' separates label and directory (labels such as "E = 2e5").
    loaded = [(a.rsplit("=", 1)[0].strip(), load(a.rsplit("=", 1)[1])) for a in args]
    runs = [(label, pairs) for label, (pairs, _) in loaded]
    cases = [c for c, p in runs[0][1].items() if p.get("published")]
    published = {c: runs[0][1][c] for c in cases}
    # Ad and D_a/Rg0 of every case from the repository's case table.
    table_path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "configs", "cases.json")
    table = {p["case"]: (f"{p['Ad']:.0f}", f"{p['Da_over_Rg0']:.2f}") for p in json.load(open(table_path))["pair"]}
    print("| case | Ad | D_a/Rg0 | study | " + " | ".join(l for l, _ in runs) + " |")
    print("|---|---|---|---|" + "---|" * len(runs))
    for c in cases:
        ref = published[c]
        row = [p.get(c) for _, p in runs]
        ad, da = table.get(c, ("", ""))
        study = SHORT.get(ref["published"], ref["published"]) + " " + " + ".join(str(s) for s in ref["published_sizes"])
        print(f"| {c} | {ad} | {da} | {study} | " + " | ".join(cell(p) for p in row) + " |")
    common = [c for c in cases if all(p.get(c) and p[c].get("computed") is not None for _, p in runs)]
    print()
    print("| campaign | matching / finished | matching on the " + f"{len(common)} cases all finished |")
    print("|---|---|---|")
    for label, p in runs:
        done = [c for c in cases if p.get(c) and p[c].get("computed") is not None]
        ok = sum(1 for c in done if p[c].get("matches"))
        ok_common = sum(1 for c in common if p[c].get("matches"))
        print(f"| {label} | {ok} / {len(done)} | {ok_common} / {len(common)} |")
    # Single runs: the reference's words beside each campaign's fragments.
    singles = sorted({c for _, (_, s) in loaded for c, p in s.items() if p.get("published")}, key=lambda c: int(c.split(".")[1]))
    if singles:
        print()
        print("| single case | study | " + " | ".join(l for l, _ in loaded) + " |")
        print("|---|---|" + "---|" * len(loaded))
        for c in singles:
            ref = next(s[c]["published"] for _, (_, s) in loaded if c in s)
            cells = []
            for _, (_, s) in loaded:
                p = s.get(c)
                cells.append("—" if p is None else f"{p['fragments']} fragment(s): {' + '.join(str(x) for x in p['sizes'])}" + (f", {p['lone']} lone" if p.get("lone") else ""))
            print(f"| {c} | {ref} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
