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
