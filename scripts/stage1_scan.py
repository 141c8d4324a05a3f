"""Stage-1 calibration scan (issue #17, docs/methods.md §2): grow agglomerates from
one spun-up field with several sets of the parameters the study does not
state, and tabulate what each gave against the study's population.

Usage: python3 scripts/stage1_scan.py SCAN.json OUT [--only NAME ...] [--table]

SCAN.json: {"field": {...}, "common": {...}, "rows": [{"name": ..., "set": {...}}, ...]}
  field   the TurbConfig fields of the spin-up (grid, nu, spinup_time, ...);
  common  fields every growth shares (grow_time, stop_at_size, fit_min_size, ...);
  rows    each row's own fields (surface_energy, theta_crit, friction, young, damping, ...).
          A row with "from": OTHER continues OTHER's finished growth from its
          final state with a later stop (its "set" may only change
          grow_time and stop_at_size): the stop rule is scanned at the cost
          of the extension alone.
The spin-up runs once (OUT/spin); row NAME grows in OUT/NAME (its config in
OUT/NAME/config.json; a finished row is skipped, an interrupted one resumes).
--table only prints the Markdown table of the finished rows.
Needs the release build: target/release/turb-agglom.
"""
import json
import os
import shutil
import subprocess
import sys

EXE = os.path.join(os.path.dirname(__file__), "..", "target", "release", "turb-agglom")
# The study's population (docs/methods.md §2; configs/study_reference.json, stage1).
STUDY = {"d_f": 2.12, "coordination": 3.9, "targets": {"G1": (328, 4.81), "G2": (269, 4.40), "G3": (577, 6.17)}}


def run(args, log):
    with open(log, "a") as f:
        r = subprocess.run(args, stdout=f, stderr=subprocess.STDOUT)
    if r.returncode == 75:
        # Stopped by a signal with its checkpoint written: rerunning this script continues it.
        print(f"stopped by a signal, checkpoint written; rerun the same command to continue (log {log})", file=sys.stderr)
        sys.exit(75)
    if r.returncode != 0:
        sys.exit(f"{' '.join(args)} failed with status {r.returncode}; see {log}")


def write_config(path, cfg):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        json.dump(cfg, f, indent=1)


STOP_RULE = {"grow_time", "stop_at_size"}


def row_set(scan, row):
    """A row's own fields, after those of the row it continues."""
    src = row.get("from")
    if src is None:
        return dict(row["set"])
    rows = {r["name"]: r for r in scan["rows"]}
    if src not in rows:
        sys.exit(f"row {row['name']}: from {src!r}: no such row")
    changed = set(row["set"]) - STOP_RULE
    if changed:
        sys.exit(f"row {row['name']}: a continued row may change only {sorted(STOP_RULE)}, not {sorted(changed)}")
    return {**row_set(scan, rows[src]), **row["set"]}


def grow(scan, out, row):
    cfg = {**scan["field"], **scan.get("common", {}), **row_set(scan, row), "export": [{"name": n, "size": s, "rg_over_d": g} for n, (s, g) in STUDY["targets"].items()]}
    d = os.path.join(out, row["name"])
    conf = os.path.join(d, "config.json")
    write_config(conf, cfg)
    if os.path.exists(os.path.join(d, "grow.json")):
        print(f"{row['name']}: done earlier, kept", flush=True)
        return
    src = row.get("from")
    if src is not None and not os.path.exists(os.path.join(d, "checkpoint.h5")):
        final = os.path.join(out, src, "final_state.h5")
        if not os.path.exists(os.path.join(out, src, "grow.json")) or not os.path.exists(final):
            sys.exit(f"row {row['name']} continues {src}, which has not finished (grow it first: --only {src})")
        # Its final state is a growth checkpoint: resuming from it continues the run.
        shutil.copyfile(final, os.path.join(d, "checkpoint.h5.part"))
        os.replace(os.path.join(d, "checkpoint.h5.part"), os.path.join(d, "checkpoint.h5"))
        print(f"{row['name']}: continuing {src} from its final state", flush=True)
    print(f"{row['name']}: growing ({row['set']})", flush=True)
    run([EXE, "grow", "--config", conf, "--field", os.path.join(out, "spin", "turbulence.h5"), "--out", d, "--resume"], os.path.join(d, "log.txt"))


def fmt(v, p=2):
    return "–" if v is None else f"{v:.{p}f}"


def table(scan, out):
    lines = [
        "| row | set | t | largest 5 | d_f, k_f (N ≥ 2) | d_f, k_f (N ≥ 20) | coord. N ≥ 20 / ≥ 100 | G1 (328, 4.81) | G2 (269, 4.40) | G3 (577, 6.17) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in scan["rows"]:
        d = os.path.join(out, row["name"])
        try:
            g = json.load(open(os.path.join(d, "grow.json")))
            f = json.load(open(os.path.join(d, "fractal_fit.json")))
        except FileNotFoundError:
            continue
        ex = {e["name"]: e for e in g["exported"]}
        cells = []
        for name in STUDY["targets"]:
            e = ex.get(name)
            cells.append("–" if e is None else f"{e['n']}, {e['rg_over_d']:.2f}, C {e['coordination']:.2f} (dist {e['distance']:.2f})")
        c20, c100 = (c["mean"] for c in f["coordination"])
        lines.append(
            f"| {row['name']} | `{json.dumps(row_set(scan, row))}`{' (continues ' + row['from'] + ')' if 'from' in row else ''} | {g['time']:.2f} | {' '.join(map(str, g['largest']))} | "
            f"{fmt(f['d_f'])}, {fmt(f['k_f'])} | {fmt(f['n_ge_20']['d_f'])}, {fmt(f['n_ge_20']['k_f'])} | {fmt(c20)} / {fmt(c100)} | " + " | ".join(cells) + " |"
        )
    return "\n".join(lines)


def main():
    args = sys.argv[1:]
    if len(args) < 2:
        sys.exit(__doc__)
    scan, out = json.load(open(args[0])), args[1]
    if "--table" in args:
        print(table(scan, out))
        return
    only = args[args.index("--only") + 1 :] if "--only" in args else None
    spin = os.path.join(out, "spin")
    if not os.path.exists(os.path.join(spin, "turbulence.h5")):
        write_config(os.path.join(spin, "config.json"), {**scan["field"], "export": []})
        print("spin-up", flush=True)
        run([EXE, "spinup", "--config", os.path.join(spin, "config.json"), "--out", spin, "--resume"], os.path.join(spin, "log.txt"))
    for row in scan["rows"]:
        if only is None or row["name"] in only:
            grow(scan, out, row)
    print(table(scan, out))


if __name__ == "__main__":
    main()
