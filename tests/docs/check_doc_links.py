#!/usr/bin/python3
"""Every link in the project's documentation resolves inside the repository.

usage: check_doc_links.py REPO_ROOT [FILE.md ...]   (default: README.md and docs/**/*.md)

For each Markdown file: every link and image target that is not a URL must name a file or
folder that exists in the repository (relative to the file, as GitHub resolves it), and its
#anchor, if any, must be a heading of the target (GitHub's slugs); a URL is not fetched. A path
in inline code that starts with ../ must also stay inside the repository and exist. Code fences
are skipped. Prints each dead link with its file and line, then "doc links: N checked, M dead",
and exits 1 when any is dead.
"""
import os
import re
import sys

LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
CODE_SPAN = re.compile(r"(`+)(.+?)\1")
URL = re.compile(r"^[a-z][a-z0-9+.-]*:", re.I)


def strip_fences(text):
    """The file's lines with fenced code blocks blanked (line numbers kept)."""
    out, fence = [], None
    for line in text.split("\n"):
        m = re.match(r"^\s*(```+|~~~+)", line)
        if fence is None and m:
            fence = m.group(1)[0] * 3
            out.append("")
        elif fence is not None:
            if line.strip().startswith(fence):
                fence = None
            out.append("")
        else:
            out.append(line)
    return out


def slug(heading):
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    h = re.sub(r"`|\*\*|__", "", heading.strip()).lower()
    h = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", h)  # a link in a heading keeps its text
    h = re.sub(r"[^\w\- ]", "", h)
    return h.replace(" ", "-")


def anchors(path, cache={}):
    if path not in cache:
        seen, found = {}, set()
        with open(path, encoding="utf-8") as f:
            for line in strip_fences(f.read()):
                m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
                if not m:
                    continue
                s = slug(m.group(1))
                n = seen.get(s, 0)
                seen[s] = n + 1
                found.add(s if n == 0 else f"{s}-{n}")
        cache[path] = found
    return cache[path]


def inside(root, path):
    root, path = os.path.realpath(root), os.path.realpath(path)
    return path == root or path.startswith(root + os.sep)


def check_file(root, md, problems):
    checked = 0
    with open(md, encoding="utf-8") as f:
        lines = strip_fences(f.read())
    here = os.path.dirname(md)
    rel = os.path.relpath(md, root)
    for no, line in enumerate(lines, 1):
        spans = [m.group(2).strip() for m in CODE_SPAN.finditer(line)]
        prose = CODE_SPAN.sub(lambda m: "\0" * len(m.group(0)), line)
        for m in LINK.finditer(prose):
            target = m.group(1)
            checked += 1
            if URL.match(target):
                continue
            path, _, anchor = target.partition("#")
            dest = os.path.normpath(os.path.join(here, path)) if path else md
            if not inside(root, dest):
                problems.append(f"{rel}:{no}: {target}: points outside the repository")
            elif not os.path.exists(dest):
                problems.append(f"{rel}:{no}: {target}: no such file or folder")
            elif anchor and dest.endswith(".md") and anchor not in anchors(dest):
                problems.append(f"{rel}:{no}: {target}: no heading #{anchor} in "
                                f"{os.path.relpath(dest, root)}")
        for s in spans:
            if not s.startswith("../"):
                continue
            checked += 1
            path = s.split()[0].split("#")[0]
            dest = os.path.normpath(os.path.join(here, path))
            if not inside(root, dest):
                problems.append(f"{rel}:{no}: `{s}`: a path outside the repository")
            elif not os.path.exists(dest):
                problems.append(f"{rel}:{no}: `{s}`: no such file or folder")
    return checked


def main(argv):
    if not argv:
        print(__doc__)
        return 2
    root = os.path.abspath(argv[0])
    files = [os.path.join(root, f) for f in argv[1:]]
    if not files:
        files = [os.path.join(root, "README.md")]
        for d, _, names in os.walk(os.path.join(root, "docs")):
            files += [os.path.join(d, n) for n in sorted(names) if n.endswith(".md")]
    problems, checked = [], 0
    for md in files:
        if not os.path.isfile(md):
            problems.append(f"{os.path.relpath(md, root)}: missing")
            continue
        checked += check_file(root, md, problems)
    for p in problems:
        print(p)
    print(f"doc links: {checked} checked, {len(problems)} dead")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
