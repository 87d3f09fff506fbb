#!/usr/bin/env python3
"""No function in apps/ core/ sim/ predictor/ eval/ is longer than 100 lines,
except those on the allow-list below, each with its reason.

Functions and their extents come from Universal Ctags (Debian's
universal-ctags). A lambda counts within the function that holds it.
    check_function_length.py REPO_ROOT
"""
import json
import re
import pathlib
import shutil
import subprocess
import sys

LIMIT = 100
FOLDERS = ["apps", "core", "sim", "predictor", "eval"]
# "file:function": why it may be longer.
ALLOWED = {}


def main(root):
    root = pathlib.Path(root)
    ctags = shutil.which("ctags-universal") or shutil.which("ctags")
    if not ctags:
        print("check_function_length: Universal Ctags is missing (apt-get install universal-ctags)")
        return 1
    files = sorted(str(p.relative_to(root)) for f in FOLDERS for ext in ("*.cpp", "*.h", "*.inc")
                   for p in (root / f).glob(ext))
    out = subprocess.run([ctags, "--output-format=json", "--fields=+ne", "--kinds-C++=f",
                          "--language-force=C++", "-f", "-"] + files,
                         cwd=root, check=True, capture_output=True, text=True).stdout
    long_ones, seen = [], set()
    for line in out.splitlines():
        tag = json.loads(line)
        if "end" not in tag:
            continue
        n = tag["end"] - tag["line"] + 1
        scope = re.sub(r"__anon[0-9a-f]+", "(anonymous)", tag.get("scope", ""))
        key = f"{tag['path']}:{scope + '::' if scope else ''}{tag['name']}"
        if n <= LIMIT:
            continue
        seen.add(key)
        if key in ALLOWED:
            continue
        long_ones.append((n, key, tag["line"]))
    for n, key, line in sorted(long_ones, reverse=True):
        print(f"{key} (line {line}): {n} lines, more than {LIMIT}")
    stale = sorted(set(ALLOWED) - seen)
    for key in stale:
        print(f"{key}: on the allow-list but no longer over {LIMIT} lines; remove it")
    checked = len(out.splitlines())
    print(f"function length: {checked - len(long_ones)} passed, {len(long_ones) + len(stale)} failed")
    return 1 if long_ones or stale else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
