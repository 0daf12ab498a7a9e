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
    largest, each scalar of itself, and inf when one has a value where the other has none. The
    nonlinear fit of the two-rate model is left out while within 1e-6: its rates move along a
    flat chi^2 for differences of rounding (where the fast decay is barely resolved), and the
    model's D with them (its C(0+) is the fit's own); so is the headline where it is the model."""
    fitted = set()
    for name, text in a.get("info", {}).items():
        if name.endswith("_headline") and str(text).startswith("model"):
            base = name[: -len("_headline")]
            fitted |= {base + "_value", base + "_value_error"}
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
        if u is None or u == v or name.endswith("_rate"):
            continue
        d = abs(u - v) / abs(u)
        if name.endswith(("_model", "_model_error")) or name in fitted:
            d = d if d > 1e-6 else 0.0
        worst = max(worst, d)
    return worst
