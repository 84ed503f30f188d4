"""README and docs/ point only inside the repository, at files that exist."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"\]\(([^)\s]+)\)")
#: pages linked before they exist (none)
PENDING: set = set()


def _links():
    for page in PAGES:
        for target in LINK.findall(page.read_text()):
            yield page, target


def test_no_page_points_outside_the_repository():
    outside = []
    for page in PAGES:
        text = page.read_text()
        outside += [(page.name, m) for m in re.findall(r"\.\./shared|/work/|seeds/", text)]
    for page, target in _links():
        if re.match(r"[a-z]+:", target):
            outside.append((page.name, target))
            continue
        path = (page.parent / target.split("#")[0]).resolve()
        if ROOT.resolve() not in path.parents and path != ROOT.resolve():
            outside.append((page.name, target))
    assert outside == []


def test_every_link_names_a_file_of_the_repository():
    missing = []
    for page, target in _links():
        path = (page.parent / target.split("#")[0]).resolve()
        if not path.exists() and path.name not in PENDING:
            missing.append((page.name, target))
    assert missing == []


def test_the_readme_is_short_and_links_every_doc_page():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 250
    for page in (ROOT / "docs").glob("*.md"):
        assert f"docs/{page.name}" in readme, page.name
