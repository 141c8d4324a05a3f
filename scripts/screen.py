#!/usr/bin/env python3
"""The fast screen of stage 2's contact set-up (issue #35): run the screen's
cases (A.4 and A.1 at 64^3) for each variant of a screen config, summarise
each case, and print one table over the variants.

    python3 scripts/screen.py configs/screen64.json OUT [--only NAME ...] [-j 2]

For each variant the script writes OUT/NAME/study.json (the base study
config with the screen's cases selected and the variant's stage2 values
applied; a variant's "stage1": {"files": {"G1": PATH}} replaces the base's
agglomerate files by name, to screen other agglomerates), runs `pipeline
run` on it (finished cases are skipped, so a second call only prints), writes the case summaries with `postproc
summarize` into OUT/NAME/summaries, and prints per variant: f and f/f_fluid,
the rigid-body fit, Rg and c_agg oscillation, coordination (mean and second
moment), the second moments of slip and relative rotation, contacts broken
and formed per time unit and the fractions at their sliding and rolling
yield, and A.1's fragments. To commit a variant's summaries:
cp OUT/NAME/summaries/*.json results/screen64/NAME/.
Needs the release build (make build, or cargo build --release), or AGGLO_BIN
naming a folder with pipeline and postproc.
"""
import argparse
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# AGGLO_BIN: a folder of the binaries to use instead (e.g. a copy, so that
# the tree can be rebuilt while a screen runs).
BIN = os.environ.get("AGGLO_BIN") or os.path.join(ROOT, "target", "release")


def study_config(screen_path, screen, variant, out):
    here = os.path.dirname(os.path.abspath(screen_path))
    base_path = os.path.join(here, screen["base"])
    with open(base_path) as f:
        base = json.load(f)
    base_dir = os.path.dirname(base_path)
    absolute = lambda p: p if os.path.isabs(p) else os.path.normpath(os.path.join(base_dir, p))
    cfg = dict(base)
    cfg["name"] = f"screen variant {variant['name']}"
    cfg["select"] = screen["cases"]
    cfg["cases"] = absolute(base["cases"])
    if "reference" in base:
        cfg["reference"] = absolute(base["reference"])
    s1 = dict(base["stage1"])
    if "files" in s1:
        s1["files"] = {k: absolute(v) for k, v in s1["files"].items()}
    # A variant's own agglomerate files (paths relative to the screen config)
    # replace the base's, name by name.
    screen_dir = os.path.dirname(os.path.abspath(screen_path))
    for k, v in variant.get("stage1", {}).get("files", {}).items():
        s1.setdefault("files", {})[k] = v if os.path.isabs(v) else os.path.normpath(os.path.join(screen_dir, v))
    cfg["stage1"] = s1
    s2 = dict(base["stage2"])
    s2.update(variant.get("stage2", {}))
    cfg["stage2"] = s2
    cfg["out"] = os.path.join(out, "run")
    return cfg


def row(name, summaries):
    by = {s["case"]: s for s in summaries}
    a4, a1 = by.get("A.4"), by.get("A.1")
    cells = [name]
    if a4 and a4.get("diagnostics"):
        d = a4["diagnostics"]
        fmt = lambda v, p: "–" if v is None else f"{v:.{p}f}"
        cells += [
            "whole" if len(a4["sizes"]) == 1 else " + ".join(map(str, a4["sizes"][:4])),
            fmt(d.get("frequency"), 4),
            fmt(d.get("frequency_ratio"), 3),
            fmt(d.get("rigid_ratio"), 3),
            f"{d['rg_oscillation_pct']:.1f} %",
            f"{d['c_agg_oscillation_pct']:.1f} %",
            f"{d['coordination_mean']:.2f}",
            f"{d['mu_coordination'][0]:.3f}",
            f"{d['mu_slip'][0]:.2f}–{d['mu_slip'][1]:.2f}",
            f"{d['mu_rotation'][0]:.2f} → {d['mu_rotation'][1]:.2f}",
        ]
        e = a4.get("contact_events")
        cells += [f"{e['broken_per_time']:.1f} / {e['formed_per_time']:.1f}", f"{100 * e['sliding_fraction']:.1f} % / {100 * e['rolling_fraction']:.1f} %"] if e else ["–", "–"]
    else:
        cells += ["no run"] + [""] * 11
    if a1:
        cells.append(f"{len(a1['sizes'])} fragments + {a1['lone']} lone: " + ", ".join(map(str, a1["sizes"][:10])) + (" …" if len(a1["sizes"]) > 10 else ""))
    else:
        cells.append("no run")
    return "| " + " | ".join(cells) + " |"


def main(argv):
    ap = argparse.ArgumentParser(description="The fast screen of stage 2's contact set-up (issue #35).")
    ap.add_argument("screen", help="screen config, e.g. configs/screen64.json")
    ap.add_argument("out", help="output folder")
    ap.add_argument("--only", nargs="+", default=[], help="variants to run (default: all)")
    ap.add_argument("-j", "--jobs", default="2", help="cases side by side (default 2)")
    a = ap.parse_args(argv)
    with open(a.screen) as f:
        screen = json.load(f)
    unknown = set(a.only) - {v["name"] for v in screen["variants"]}
    if unknown:
        print(f"screen: {a.screen}: no variant {', '.join(sorted(unknown))}", file=sys.stderr)
        return 2
    rows = []
    for v in screen["variants"]:
        if a.only and v["name"] not in a.only:
            continue
        vout = os.path.abspath(os.path.join(a.out, v["name"]))
        os.makedirs(vout, exist_ok=True)
        cfg_path = os.path.join(vout, "study.json")
        with open(cfg_path, "w") as f:
            json.dump(study_config(a.screen, screen, v, vout), f, indent=2)
        print(f"screen: variant {v['name']}: {cfg_path}", file=sys.stderr)
        r = subprocess.run([os.path.join(BIN, "pipeline"), "run", "--config", cfg_path, "-j", a.jobs])
        if r.returncode != 0:
            print(f"screen: variant {v['name']}: pipeline exited with {r.returncode}", file=sys.stderr)
            return r.returncode
        summaries = os.path.join(vout, "summaries")
        r = subprocess.run([os.path.join(BIN, "postproc"), "summarize", os.path.join(vout, "run", "cases"), "--into", summaries], stdout=subprocess.DEVNULL)
        if r.returncode != 0:
            return r.returncode
        loaded = []
        for name in sorted(os.listdir(summaries)):
            with open(os.path.join(summaries, name)) as f:
                loaded.append(json.load(f))
        rows.append(row(v["name"], loaded))
    print("| variant | A.4 | f | f / f_fluid | rigid fit | Rg osc. | c_agg osc. | coordination | μ(coordination) | μ(slip) | μ(rotation) | broken / formed per time | at sliding / rolling yield | A.1 |")
    print("|---" * 14 + "|")
    for r in rows:
        print(r)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
