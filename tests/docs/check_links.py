#!/usr/bin/env python3
"""Every relative link and image in README.md and docs/*.md resolves.

A link is [text](target) or ![alt](target) outside fenced code. A target
with a scheme (https:, mailto:) is not checked; a path must exist relative
to the page; an anchor (#x, page.md#x) must name a heading of that page
(GitHub's slugs). Prints each broken link and exits 1 if there is one.
    check_links.py REPO_ROOT
"""
import pathlib
import re
import sys

LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def strip_code(text):
    """The page without fenced code blocks and inline code spans."""
    out, fenced = [], False
    for line in text.split("\n"):
        if line.lstrip().startswith("```"):
            fenced = not fenced
            out.append("")
            continue
        out.append("" if fenced else re.sub(r"`[^`]*`", "", line))
    return "\n".join(out)


def slug(heading):
    s = heading.strip().lower()
    s = re.sub(r"[^\w\- ]", "", s)
    return s.replace(" ", "-")


def anchors(page):
    text = strip_code(page.read_text(encoding="utf-8"))
    seen, out = {}, set()
    for line in text.split("\n"):
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if not m:
            continue
        s = slug(m.group(1))
        n = seen.get(s, 0)
        out.add(s if n == 0 else f"{s}-{n}")
        seen[s] = n + 1
    return out


def main(root):
    root = pathlib.Path(root)
    pages = [root / "README.md"] + sorted((root / "docs").glob("*.md"))
    broken, checked = [], 0
    for page in pages:
        text = strip_code(page.read_text(encoding="utf-8"))
        for n, line in enumerate(text.split("\n"), 1):
            for m in LINK.finditer(line):
                target = m.group(1)
                if re.match(r"^[a-z][a-z0-9+.-]*:", target):
                    continue
                checked += 1
                path, _, anchor = target.partition("#")
                dest = (page.parent / path).resolve() if path else page
                where = f"{page.relative_to(root)}:{n}: {target}"
                if not dest.exists():
                    broken.append(f"{where}: no such file {dest}")
                elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
                    broken.append(f"{where}: no heading '#{anchor}' in {dest.name}")
    for b in broken:
        print(b)
    print(f"links: {checked - len(broken)} passed, {len(broken)} failed "
          f"({len(pages)} pages)")
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
