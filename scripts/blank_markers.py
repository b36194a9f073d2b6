#!/usr/bin/env python3
"""Blank the given markers' cells in a TRC file for frames first..last (0-based, inclusive)."""
import sys
src, dst, first, last = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
names = sys.argv[5].split(",")
lines = open(src).read().split("\n")
head = lines[3].split("\t")
cols = []
for i, h in enumerate(head):
    if h and h.split(":")[-1] in names:
        cols.append(i)
assert len(cols) == len(names), (cols, names)
out = lines[:5]
row = 0
for ln in lines[5:]:
    if not ln.strip() or not ln.split("\t")[0].strip().isdigit():
        out.append(ln)
        continue
    c = ln.split("\t")
    if first <= row <= last:
        for i in cols:
            c[i:i + 3] = ["", "", ""]
    out.append("\t".join(c))
    row += 1
open(dst, "w").write("\n".join(out))
