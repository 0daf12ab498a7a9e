"""Counting checks for the Python end-to-end tests: each prints FAIL lines and a closing
'N passed, N failed' line, and exits non-zero on any failure."""
import sys

passed = failed = 0


def check(ok, what):
    global passed, failed
    if ok:
        passed += 1
    else:
        failed += 1
        print("FAIL:", what)


def finish():
    print(f"{passed} passed, {failed} failed")
    sys.exit(1 if failed else 0)


def difference(a, b):
    """The largest relative difference of two JSON results of cg: each column's values of its
    largest, each scalar of itself (the two-rate model's fitted rates left out: where the fast
    decay is barely resolved they move along a flat chi^2 for differences of rounding); inf when
    one has a value where the other has none."""
    worst = 0.0
    for name, x in a["columns"].items():
        y = b["columns"][name]
        big = max((abs(v) for v in x if v is not None), default=0) or 1
        for u, v in zip(x, y):
            if (u is None) != (v is None):
                return float("inf")
            if u is not None:
                worst = max(worst, abs(u - v) / big)
    for name, u in a["scalars"].items():
        v = b["scalars"][name]
        if (u is None) != (v is None):
            return float("inf")
        if u is not None and u != v and not name.endswith("_rate"):
            worst = max(worst, abs(u - v) / abs(u))
    return worst
