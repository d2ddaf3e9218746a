#!/usr/bin/env python3
"""Join the output folders of a run continued with `tsubu run --resume` into one folder.

    python3 scripts/join_runs.py OUT SEG1 SEG2 ...

SEG1, SEG2, ... are the `--out` folders of the first run and of each resumed part, in order.
OUT gets series.csv and bed.csv (the header of SEG1, then the rows of each part whose step is
beyond the last step already written: a resumed part repeats its first step), links to every
VTK snapshot (a snapshot of a step already linked is skipped), and segments.json (each part's
summary.json: first and last step, step time). Paths are absolute; OUT is created."""
import json
import os
import sys


def join_csv(name, segs, out):
    last = None
    header = None
    rows = []
    for s in segs:
        p = os.path.join(s, name)
        if not os.path.exists(p):
            continue
        with open(p) as f:
            lines = f.read().splitlines()
        if not lines:
            continue
        if header is None:
            header = lines[0]
        elif lines[0] != header:
            sys.exit(f"{p}: header differs from the first part's")
        col = header.split(",").index("step")
        for line in lines[1:]:
            step = int(line.split(",")[col])
            if last is None or step > last:
                rows.append(line)
                last = step
    if header is not None:
        with open(os.path.join(out, name), "w") as f:
            f.write("\n".join([header] + rows) + "\n")
    return len(rows)


def main(out, segs):
    os.makedirs(out, exist_ok=True)
    counts = {n: join_csv(n, segs, out) for n in ("series.csv", "bed.csv")}
    linked = 0
    parts = []
    for s in segs:
        for f in sorted(os.listdir(s)):
            if f.endswith(".vtk"):
                dst = os.path.join(out, f)
                if not os.path.lexists(dst):
                    os.symlink(os.path.abspath(os.path.join(s, f)), dst)
                    linked += 1
        sp = os.path.join(s, "summary.json")
        if os.path.exists(sp):
            with open(sp) as f:
                parts.append({"dir": os.path.abspath(s), **json.load(f)})
    with open(os.path.join(out, "segments.json"), "w") as f:
        json.dump(parts, f, indent=1)
    total = sum(p.get("step_time_s", 0.0) for p in parts)
    print(f"{out}: {counts['series.csv']} series rows, {counts['bed.csv']} bed rows, "
          f"{linked} VTK files, {len(parts)} parts, step time {total:.0f} s")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2:])
