"""The documentation stays navigable: every relative link resolves, every #anchor names a
heading of its target, and the top README stays a newcomer's page (no ROS needed)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README_MAX_LINES = 250
PAGES = sorted([REPO / 'README.md', *(REPO / 'docs').glob('*.md'), *(REPO / 'src').glob('*/README.md')])

FENCE = re.compile(r'^(```|~~~).*?^\1', re.M | re.S)
INLINE_CODE = re.compile(r'`[^`\n]*`')
LINK = re.compile(r'!?\[[^\]]*\]\(([^)\s]+)\)')
HEADING = re.compile(r'^#{1,6}\s+(.+?)\s*#*\s*$', re.M)


def _prose(text: str) -> str:
    """The text without fenced code blocks, where neither links nor headings count."""
    return FENCE.sub('', text)


def anchors(path: Path) -> set[str]:
    """GitHub's anchors of a markdown file's headings (lower case, punctuation dropped, '-' for spaces)."""
    seen: dict[str, int] = {}
    out = set()
    for title in HEADING.findall(_prose(path.read_text(encoding='utf-8'))):
        title = re.sub(r'\[([^\]]*)\]\([^)]*\)', r'\1', title).replace('`', '')
        slug = re.sub(r'[^\w\- ]', '', title.strip().lower()).replace(' ', '-')
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f'{slug}-{n}')
    return out


def links(path: Path) -> list[str]:
    """The link targets in a markdown file's prose (not in code)."""
    return LINK.findall(INLINE_CODE.sub('', _prose(path.read_text(encoding='utf-8'))))


def broken_links(path: Path, root: Path = REPO) -> list[str]:
    """Each relative link of the file whose target or anchor does not exist, with the reason (paths from root)."""
    bad = []
    for target in links(path):
        if re.match(r'^[a-z][a-z0-9+.-]*:', target):  # http:, https:, mailto:
            continue
        file_part, _, anchor = target.partition('#')
        dest = (path.parent / file_part).resolve() if file_part else path
        if not dest.exists():
            shown = dest.relative_to(root) if root in dest.parents else dest
            bad.append(f'{target}: {shown} does not exist')
        elif anchor and dest.suffix == '.md' and anchor not in anchors(dest):
            bad.append(f'{target}: no heading #{anchor} in {dest.relative_to(root)}')
    return bad


@pytest.mark.parametrize('page', PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_links_resolve(page: Path) -> None:
    assert broken_links(page) == []


def test_readme_is_short() -> None:
    lines = (REPO / 'README.md').read_text(encoding='utf-8').count('\n')
    assert lines <= README_MAX_LINES, f'README.md has {lines} lines, more than {README_MAX_LINES}'


def test_checker_finds_a_broken_link_and_anchor(tmp_path: Path) -> None:
    """The check itself can fail: a missing file and a missing anchor are both reported."""
    (tmp_path / 'a.md').write_text('# Title one\n\n[ok](#title-one) [gone](b.md) [bad](#nope)\n'
                                   '```\n[in code](missing.md)\n```\n', encoding='utf-8')
    bad = broken_links(tmp_path / 'a.md', root=tmp_path)
    assert len(bad) == 2 and 'b.md' in bad[0] and '#nope' in bad[1]
