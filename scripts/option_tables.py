"""The option tables of docs/guide.md are what `cg options --markdown` prints, made from the
estimators' descriptors. Without --check this rewrites them between their markers; with --check
it fails (exit 1) when they differ, so that the docs cannot drift from the code.

usage: /usr/bin/python3 scripts/option_tables.py CG_BINARY [--check]
"""
import os
import subprocess
import sys

BEGIN = "<!-- begin: cg options --markdown -->"
END = "<!-- end: cg options --markdown -->"

binary = sys.argv[1]
guide = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "docs", "guide.md")
tables = subprocess.run([binary, "options", "--markdown"], check=True, capture_output=True,
                        text=True).stdout
with open(guide) as f:
    text = f.read()
if text.count(BEGIN) != 1 or text.count(END) != 1:
    sys.exit(f"{guide}: needs one '{BEGIN}' and one '{END}'")
head, rest = text.split(BEGIN)
_, tail = rest.split(END)
new = f"{head}{BEGIN}\n{tables}{END}{tail}"
if "--check" in sys.argv:
    if new != text:
        sys.exit(f"{guide}: the option tables differ from `cg options --markdown`; run "
                 f"/usr/bin/python3 scripts/option_tables.py {binary}")
    print("the guide's option tables are cg options --markdown")
elif new != text:
    with open(guide, "w") as f:
        f.write(new)
    print(f"rewrote the option tables of {guide}")
