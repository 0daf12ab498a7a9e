"""Every documented command that runs on the bundled data, run as written (issue 12): the `cg ...`
lines of the code blocks of README.md and docs/guide.md whose files are all in the repository.
Commands on files the docs only name as examples (run.dump, traj.trr) are counted as skipped.

usage: doc_test.py CG_BINARY REPO_DIR SCRATCH_DIR
"""
import os
import re
import shlex
import shutil
import subprocess
import sys

cg, repo, scratch = sys.argv[1:4]
shutil.rmtree(scratch, ignore_errors=True)
os.makedirs(scratch)
# The commands run from a copy of the repository's data, as a user's clone would have it.
shutil.copytree(os.path.join(repo, "data-small"), os.path.join(scratch, "data-small"))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import check, finish  # noqa: E402

commands = []
for doc in ("README.md", "docs/guide.md"):
    text = open(os.path.join(repo, doc)).read()
    for block in re.findall(r"```[a-z]*\n(.*?)```", text, re.S):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split("  #")[0].strip().lstrip("$ ").strip()
            for part in line.split("&&"):
                part = part.strip()
                m = re.match(r"(?:build/release/tools/)?cg (\w.*)", part)
                if m:
                    commands.append((doc, m.group(1)))

skipped = 0
for doc, args in commands:
    words = shlex.split(args)
    # Placeholders (FILE, IN, OUT.h5md, SCENE.toml, V, T) stand for the user's own files and values.
    # Shell variables ($k in a loop) are placeholders too.
    if any(re.fullmatch(r"[A-Z][A-Z_]*(\.\.\.|\.[a-z0-9]+)?", w) or "$" in w for w in words):
        skipped += 1
        continue
    files = [w for w in words if re.search(r"\.(dump|xtc|trr|gro|h5md|h5|toml|ave|xvg|data|tpr|ndx|gz|ckpt|csv|lmp)$", w)]
    # Files the command writes (after -o, convert's output) are not needed beforehand; files under
    # out/ that an earlier documented command wrote are.
    written = {words[i + 1] for i, w in enumerate(words[:-1]) if w in ("-o", "--output")}
    if words[0] == "convert" and len(files) > 1:
        written.add(files[-1])
    missing = [f for f in files if f not in written and not os.path.exists(os.path.join(scratch, f))]
    if missing:
        skipped += 1
        continue
    p = subprocess.run([cg, *words], cwd=scratch, capture_output=True, text=True, timeout=600)
    check(p.returncode == 0, f"{doc}: cg {args} exited {p.returncode}: {p.stderr.strip()[:300]}")
check(len(commands) - skipped >= 15, f"only {len(commands) - skipped} documented commands ran")
print(f"{len(commands)} documented commands, {skipped} skipped (files not bundled)")
finish()
