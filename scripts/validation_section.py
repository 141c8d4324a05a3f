"""Print a dated section for docs/validation.md from a campaign's output
(issue #19): revision, date, cases finished, wall times, and the comparison
tables that `pipeline postproc` wrote (results/compare.md).

Usage: python3 scripts/validation_section.py CONFIG.json OUT
Run `pipeline postproc --config CONFIG.json` first so the tables are current.
"""
import datetime
import glob
import json
import os
import subprocess
import sys


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    config, out = sys.argv[1], sys.argv[2]
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip() or "unknown"
    cases = json.load(open(config))
    timings = {}
    for f in sorted(glob.glob(os.path.join(out, "cases", "*", "timing.json"))):
        t = json.load(open(f))
        timings[t["case"]] = (t.get("total_wall_seconds", t["wall_seconds"]), t.get("total_steps", t["steps"]))
    listed = subprocess.run([os.path.join(os.path.dirname(__file__), "..", "target", "release", "pipeline"), "list", "--config", config], capture_output=True, text=True).stdout.splitlines()
    finished = [l.split()[1] for l in listed if l.split()[-1] == "Finished"]
    total = len(listed)
    wall = sum(timings[c][0] for c in finished if c in timings)
    print(f"## {datetime.date.today().isoformat()}, revision {rev}: {len(finished)} of {total} cases finished\n")
    print(f"`{config}` ({cases['name']}); outputs in `{out}`. Finished: {', '.join(finished) or 'none'}.")
    print(f"Wall time of the finished cases: {wall / 3600:.2f} h (timing.json; where a process was killed without")
    print("stopping cleanly, its part is missing from the total).\n")
    print("| case | wall time (s) | steps timed |")
    print("|---|---|---|")
    for c in finished:
        w, s = timings.get(c, (float("nan"), 0))
        print(f"| {c} | {w:.0f} | {s:.0f} |")
    print()
    compare = os.path.join(out, "results", "compare.md")
    if os.path.exists(compare):
        text = open(compare).read().replace("\n### ", "\n#### ")
        print(text.replace("### ", "#### ", 1) if text.startswith("### ") else text)
    else:
        print(f"(no {compare}: run `pipeline postproc --config {config}`)")


if __name__ == "__main__":
    main()
