"""The link check: every relative link in README.md and docs/*.md names a file that
exists (and, with #anchor, a heading in it), and every repository path named in
backticks exists."""

import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
TOP = ("firmware/", "hal/", "host-sim/", "tests/", "docs/", ".ci/")


def slug(heading):
    h = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return h.replace(" ", "-")


def anchors(path):
    found, code = set(), False
    for line in path.read_text().splitlines():
        if line.startswith("```"):
            code = not code
        m = re.match(r"^#{1,6} (.*)", line)
        if m and not code:
            found.add(slug(m.group(1)))
    return found


def main():
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    problems = []
    for page in pages:
        text = page.read_text()
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if re.match(r"^[a-z]+:", target):
                continue
            file, _, anchor = target.partition("#")
            path = (page.parent / file).resolve() if file else page
            if not path.exists():
                problems.append(f"{page.relative_to(ROOT)}: no file {target}")
            elif not path.is_relative_to(ROOT):
                problems.append(f"{page.relative_to(ROOT)}: {target} is outside the repository")
            elif anchor and path.suffix == ".md" and anchor not in anchors(path):
                problems.append(f"{page.relative_to(ROOT)}: no heading #{anchor} in {path.relative_to(ROOT)}")
        for named in re.findall(r"`([\w.\-]+(?:/[\w.\-*]+)+/?)`", text):
            if named.startswith(TOP) and "*" not in named and not (ROOT / named).exists():
                problems.append(f"{page.relative_to(ROOT)}: names {named}, which does not exist")
    for p in problems:
        print(p)
    print(f"{len(pages)} pages, {len(problems)} problems")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
