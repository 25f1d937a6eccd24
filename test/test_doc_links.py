"""README.md and docs/*.md: every relative link and image resolves, the README stays short.

A link `[text](path)` or `[text](path#anchor)` must name a file or folder of the repository
(relative to the page, or to the repository root when it starts with `/`), and an anchor into a
markdown page must be one of that page's headings, slugged as GitHub slugs them. Links inside
code (fenced blocks, inline spans) are not links and are not checked. The checker is tested on a
page made to fail, so that a checker that finds nothing cannot pass for one that finds no
problem.
"""

from pathlib import Path
import re
from urllib.parse import unquote

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / 'README.md'
README_MAX_LINES = 300
README_MAX_LINE_LENGTH = 200

FENCE = re.compile(r'^(```|~~~).*?^\1[ \t]*$', flags=re.S | re.M)
INLINE_CODE = re.compile(r'(`+)(?!`).+?(?<!`)\1(?!`)', flags=re.S)
# [text](target) or [text](target "title"); an image is the same with a leading '!'
INLINE_LINK = re.compile(r'(!?)\[((?:[^\[\]]|\[[^\]]*\])*)\]'
                         r'\(\s*<?([^)\s>]*)>?(?:\s+"[^"]*")?\s*\)')
REFERENCE_DEFINITION = re.compile(r'^ {0,3}\[([^\]]+)\]:\s*<?(\S+?)>?(?:\s+"[^"]*")?\s*$', re.M)
HTML_IMAGE = re.compile(r'<img\b[^>]*\bsrc="([^"]+)"', re.I)
HEADING = re.compile(r'^ {0,3}(#{1,6})[ \t]+(.*?)(?:[ \t]+#+)?[ \t]*$', re.M)


def _without_code_blocks(text: str) -> str:
    """The page with its fenced blocks blanked out (line numbers kept)."""
    return FENCE.sub(lambda m: '\n' * m.group(0).count('\n'), text)


def _without_code(text: str) -> str:
    """The page with fenced blocks and inline code blanked out (line numbers kept)."""
    return INLINE_CODE.sub(lambda m: ' ' * len(m.group(0)), _without_code_blocks(text))


def slug(heading: str) -> str:
    """GitHub's anchor of a heading's text (github-slugger: the rendered text, lower case,
    punctuation dropped, each space a hyphen)."""
    text = re.sub(r'!?\[([^\]]*)\]\([^)]*\)', r'\1', heading)  # a link or image: its text
    text = re.sub(r'<[^>]+>', '', text)  # inline HTML
    text = text.replace('`', '')
    text = re.sub(r'[^\w\- ]', '', text.strip().lower())
    return text.replace(' ', '-')


def anchors(page: Path) -> set[str]:
    """Every anchor GitHub gives the page's headings (repeats get -1, -2, ...)."""
    seen: dict[str, int] = {}
    found = set()
    for match in HEADING.finditer(_without_code_blocks(page.read_text(encoding='utf-8'))):
        base = slug(match.group(2))
        count = seen.get(base, 0)
        seen[base] = count + 1
        found.add(base if count == 0 else f'{base}-{count}')
    return found


def _targets(text: str):
    """(line, is_image, target) of every link, image and reference definition of a page."""
    plain = _without_code(text)
    for match in INLINE_LINK.finditer(plain):
        yield plain.count('\n', 0, match.start()) + 1, bool(match.group(1)), match.group(3)
    for match in REFERENCE_DEFINITION.finditer(plain):
        yield plain.count('\n', 0, match.start()) + 1, False, match.group(2)
    for match in HTML_IMAGE.finditer(plain):
        yield plain.count('\n', 0, match.start()) + 1, True, match.group(1)


def problems(page: Path, repo: Path = REPO) -> list[str]:
    """What does not resolve among the page's relative links and images ([] if all do)."""
    found = []
    repo = repo.resolve()
    for line, image, target in _targets(page.read_text(encoding='utf-8')):
        name = page.resolve().relative_to(repo) if page.resolve().is_relative_to(repo) \
            else page.name
        where = f'{name}:{line}: {target or "(empty)"}'
        if re.match(r'^[a-zA-Z][a-zA-Z0-9+.-]*:', target) or target.startswith('//'):
            continue  # http:, https:, mailto:, ...: not the repository's
        path_part, _, anchor = target.partition('#')
        path_part = unquote(path_part)
        if not path_part and not anchor:
            found.append(f'{where}: empty link')
            continue
        if path_part:
            base = repo if path_part.startswith('/') else page.parent
            path = (base / path_part.lstrip('/')).resolve()
            if not path.is_relative_to(repo):
                found.append(f'{where}: outside the repository')
                continue
            if not path.exists():
                found.append(f'{where}: {path.relative_to(repo)} does not exist')
                continue
            if image and not path.is_file():
                found.append(f'{where}: an image that is not a file')
                continue
        else:
            path = page
        if anchor and path.suffix == '.md' and unquote(anchor) not in anchors(path):
            found.append(f'{where}: no heading #{anchor} in {path.relative_to(repo)}')
    return found


def _pages():
    return [README] + sorted((REPO / 'docs').glob('*.md'))


@pytest.mark.parametrize('page', _pages(), ids=lambda path: str(path.relative_to(REPO)))
def test_every_relative_link_and_image_resolves(page):
    found = problems(page)
    assert not found, '\n'.join(found)


def test_the_docs_have_pages_to_check():
    names = {path.name for path in _pages()}
    assert {'README.md', 'interface.md', 'parameters.md', 'history.md'} <= names


def test_every_docs_page_is_in_the_docs_index():
    index = (REPO / 'docs' / 'README.md').read_text(encoding='utf-8')
    linked = {target.partition('#')[0] for _, _, target in _targets(index)}
    missing = [path.name for path in sorted((REPO / 'docs').glob('*.md'))
               if path.name != 'README.md' and path.name not in linked]
    assert not missing, f'docs/README.md does not link {missing}'


def test_the_readme_is_at_most_300_lines():
    lines = README.read_text(encoding='utf-8').splitlines()
    assert len(lines) <= README_MAX_LINES, f'README.md has {len(lines)} lines'


def test_no_readme_line_is_longer_than_200_characters():
    long_lines = [f'{number}: {len(line)}' for number, line in
                  enumerate(README.read_text(encoding='utf-8').splitlines(), 1)
                  if len(line) > README_MAX_LINE_LENGTH]
    assert not long_lines, f'README.md lines over {README_MAX_LINE_LENGTH} characters: ' \
        + ', '.join(long_lines)


def test_the_readme_opens_with_the_two_commands():
    text = README.read_text(encoding='utf-8')
    block = re.search(r'^```bash\n(.*?)^```', text, flags=re.S | re.M).group(1)
    commands = [line for line in block.splitlines() if line and not line.startswith('#')]
    assert commands == [
        'pip install -e . && ismpc walk --scenario config/scenarios/straight.yaml '
        '--out out/straight --overwrite',
        "pip install -e '.[test]' && ruff check . && python -m pytest -q",
    ]


@pytest.mark.parametrize('heading, anchor', [
    ("The closed loop's speed (`benchmarks/closed_loop_split.py`)",
     'the-closed-loops-speed-benchmarksclosed_loop_splitpy'),
    ('Sect. V: the gait planner', 'sect-v-the-gait-planner'),
    ('4. What RViz and Foxglove see', '4-what-rviz-and-foxglove-see'),
    ('ROS 2 Jazzy from PyPI (no ROS install)', 'ros-2-jazzy-from-pypi-no-ros-install'),
    ('A [linked](x.md) heading', 'a-linked-heading'),
    ('gait_planner', 'gait_planner'),
])
def test_headings_slug_as_on_github(heading, anchor):
    assert slug(heading) == anchor


def _link(text: str, target: str, image: bool = False) -> str:
    """A markdown link, built so that this file's own source holds none (test_ros_docs reads
    the sources' links)."""
    return f'{"!" if image else ""}[{text}]({target})'


def test_the_checker_finds_what_does_not_resolve(tmp_path):
    (tmp_path / 'pages').mkdir()
    (tmp_path / 'pages' / 'other.md').write_text('# Other\n\n## Part one\n\n## Part one\n')
    (tmp_path / 'pages' / 'picture.png').write_bytes(b'')
    fine = ' '.join([_link('a', 'pages/other.md'), _link('b', 'pages/other.md#part-one'),
                     _link('c', 'pages/other.md#part-one-1'), _link('d', '#a-section'),
                     _link('e', 'pages/'), _link('f', 'https://example.org/missing.md'),
                     _link('g', 'pages/picture.png', image=True)])
    broken = '\n'.join([_link('missing file', 'pages/missing.md'),
                        _link('missing anchor', 'pages/other.md#part-two'),
                        _link('missing local anchor', '#no-such-section'),
                        _link('missing image', 'pages/missing.png', image=True),
                        _link('folder image', 'pages', image=True),
                        _link('outside', '../../outside.md'),
                        '[ref]: pages/missing_reference.md'])
    in_code = f'`{_link("not a link", "pages/missing.md")}`\n\n' \
        f'```\n{_link("not a link either", "pages/missing.md")}\n```\n'
    page = tmp_path / 'page.md'
    page.write_text(f'# Page\n\n## A section\n\n{fine}\n{broken}\n{in_code}')
    found = problems(page, repo=tmp_path)
    assert [problem.split(': ')[1] for problem in found] == [
        'pages/missing.md', 'pages/other.md#part-two', '#no-such-section',
        'pages/missing.png', 'pages', '../../outside.md', 'pages/missing_reference.md'], found
    assert all(problem.startswith('page.md:') for problem in found)
