"""docs/: the generated pages are current, every relative link resolves, the examples hold."""

import json
from pathlib import Path
import re

import pytest
import yaml

from ismpc_ros.suite import docs

REPO = Path(__file__).resolve().parents[2]
MARKDOWN_LINK = re.compile(r'\[[^\]\n]*\]\(([^)\s]+)\)')
DOCS_REFERENCE = re.compile(r'\bdocs/[\w./-]*\.md(?:#[\w-]+)?')


def test_the_generated_pages_are_current():
    stale = docs.stale_pages()
    assert not stale, f'{stale} out of date: run python -m ismpc_ros.suite.docs'


def _slug(heading: str) -> str:
    """GitHub's anchor of a markdown heading."""
    text = re.sub(r'[^\w\- ]', '', heading.strip().lower())
    return text.replace(' ', '-')


def _anchors(path: Path) -> set[str]:
    text = path.read_text(encoding='utf-8')
    text = re.sub(r'```.*?```', '', text, flags=re.S)
    return {_slug(m.group(1)) for m in re.finditer(r'^#+\s+(.*)$', text, flags=re.M)}


def _check(target: str, base: Path) -> str:
    """Why a relative link does not resolve ('' when it does)."""
    if re.match(r'^[a-z]+:', target) or target.startswith('#') and not target[1:]:
        return ''
    path_part, _, anchor = target.partition('#')
    path = (base / path_part).resolve() if path_part else None
    if path is not None and not path.exists():
        return f'{target}: {path} does not exist'
    if anchor and (path is None or path.suffix == '.md'):
        page = path if path is not None else None
        if page is not None and anchor not in _anchors(page):
            return f'{target}: no heading #{anchor} in {page.name}'
    return ''


def _markdown_files():
    return [REPO / 'README.md'] + sorted((REPO / 'docs').glob('*.md'))


def _python_files():
    for package in ('ismpc_core', 'ismpc_ros', 'ismpc_sim_bridge', 'benchmarks', 'test'):
        yield from sorted((REPO / package).rglob('*.py'))


def test_every_relative_link_of_the_readme_and_the_docs_resolves():
    problems = []
    for path in _markdown_files():
        text = path.read_text(encoding='utf-8')
        for match in MARKDOWN_LINK.finditer(text):
            target = match.group(1)
            if target.startswith('#'):
                if target[1:] not in _anchors(path):
                    problems.append(f'{path.name}: {target}: no such heading')
                continue
            problem = _check(target, path.parent)
            if problem:
                problems.append(f'{path.name}: {problem}')
    assert not problems, '\n'.join(problems)


def test_every_docs_page_a_docstring_or_comment_cites_exists():
    problems = []
    for path in _python_files():
        text = path.read_text(encoding='utf-8')
        for match in DOCS_REFERENCE.finditer(text):
            problem = _check(match.group(0), REPO)
            if problem:
                problems.append(f'{path.relative_to(REPO)}: {problem}')
        for match in MARKDOWN_LINK.finditer(text):
            target = match.group(1)
            if '/' in target and not re.match(r'^[a-z]+:', target):
                problem = _check(target, REPO)
                if problem:
                    problems.append(f'{path.relative_to(REPO)}: {problem}')
    assert not problems, '\n'.join(problems)


def test_nothing_cites_a_contract_file_the_repository_does_not_have():
    cited = []
    for path in list(_python_files()) + _markdown_files():
        for number, line in enumerate(path.read_text(encoding='utf-8').splitlines(), 1):
            if 'INTERFACE' + '.md' in line:  # spelt so that this file does not cite it
                cited.append(f'{path.relative_to(REPO)}:{number}')
    assert not cited, 'cite docs/interface.md (or scenarios.md, outputs.md) instead: ' + \
        ', '.join(cited)


def test_the_scenario_example_of_the_docs_loads(tmp_path):
    from ismpc_core.scenario import load_scenario
    text = (REPO / 'docs' / 'scenarios.md').read_text(encoding='utf-8')
    example = re.search(r'```yaml\n(.*?)```', text, flags=re.S).group(1)
    path = tmp_path / 'example.yaml'
    path.write_text(example, encoding='utf-8')
    scenario = load_scenario(path)
    assert scenario.duration == 8.0 and len(scenario.commands) == 4 and len(scenario.pushes) == 1
    assert scenario.silent_at(7.5) and not scenario.silent_at(6.5)


def test_every_summary_key_is_documented(tmp_path):
    import dataclasses

    from ismpc_core.scenario import load_scenario
    from ismpc_ros.runs.standalone import run_walk
    scenario = dataclasses.replace(load_scenario(REPO / 'config' / 'scenarios' /
                                                 'walk_and_stop.yaml'), duration=1.0)
    summary = run_walk(scenario, tmp_path, plant='lip', plots=False)
    text = (REPO / 'docs' / 'outputs.md').read_text(encoding='utf-8')
    undocumented = [key for key in summary if f'`{key}`' not in text]
    assert not undocumented
    for key in summary['velocity_error']:
        assert f'`{key}`' in text


@pytest.mark.parametrize('name', ['ismpc.foxglove.json', 'ismpc.rviz'])
def test_the_viewer_configurations_parse(name):
    path = REPO / 'config' / name
    content = json.loads(path.read_text()) if name.endswith('.json') else \
        yaml.safe_load(path.read_text())
    assert content


def test_the_docs_generator_refuses_a_config_file_with_an_undeclared_parameter(monkeypatch,
                                                                              tmp_path):
    import shutil
    folder = tmp_path / 'config'
    shutil.copytree(REPO / 'config', folder)
    (folder / 'walk_visualizer.yaml').write_text(
        '/**/walk_visualizer:\n  ros__parameters:\n    publish_rat: 10.0\n')
    monkeypatch.setenv('ISMPC_CONFIG_DIR', str(folder))
    with pytest.raises(ValueError, match='publish_rat'):
        docs.render_parameters()


REPOSITORY_PATH = re.compile(
    r'(?<![\w/.-])((?:config|launch|docs|benchmarks|test|ismpc_core|ismpc_ros|ismpc_sim_bridge|'
    r'msg_defs|scripts)/[\w./-]+\.(?:py|md|yaml|json|rviz|msg|urdf|png))\b')


def test_every_repository_file_the_readme_docs_and_docstrings_name_exists():
    missing = []
    for path in _markdown_files() + list(_python_files()):
        for match in REPOSITORY_PATH.finditer(path.read_text(encoding='utf-8')):
            name = match.group(1)
            placeholder = re.fullmatch(r'[A-Z]', Path(name).stem) or '*' in name
            if not placeholder and not (REPO / name).exists():
                missing.append(f'{path.relative_to(REPO)}: {name}')
    assert not missing, '\n'.join(missing)
