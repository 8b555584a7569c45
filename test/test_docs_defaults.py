"""The docs state the code's defaults: a default a doc names for a setting is the code's default.

What counts as a doc naming a default (the value is the first token after the parenthesis):

- "`critic.eta` (default 100 1/s)": any name (one the code does not know fails if it looks
  like a setting: dotted, or an old flat name);
- "`learning.mode: model` (the default)" or "`name=value` (default)";
- "`spacing_m` (0.05)": a known name followed by a value in parentheses;
- a Markdown table with a column headed "default": the row's first backticked name.

Known names: the controllers' dotted settings (``SETTING_DEFAULTS``), and in
docs/reference.md the reference node's parameters. The same docs name settings by their
dotted names: a bare `eta` (a setting's last part alone, the old flat names) fails.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
import math
from pathlib import Path
import re

import pytest

from adp_tracker.controllers import SETTING_DEFAULTS

DOCS = Path(__file__).resolve().parents[1] / 'docs'
#: the docs held to the code's defaults
CHECKED = ('controller.md', 'reference.md')

_NAME = r'[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*'
#: `name` or `name=value` / `name: value`, then "(default ...", "(the default)" or "(..."
_STATEMENT = re.compile(r'`(' + _NAME + r')(?:\s*[=:]\s*([^`]+))?`\s*\('
                        r'(?:\s*(the\s+)?(default)\b\s*=?\s*)?([^)]*)')
_POWER = re.compile(r'(?:([-+]?\d+\.?\d*)\s*[×·]\s*)?10([⁰¹²³⁴⁵⁶⁷⁸⁹⁻]+)')
_FLOAT = re.compile(r'[-+]?(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?(?![\w.])', re.IGNORECASE)
_INF = re.compile(r'([-+]?)(?:\.?inf|∞)(?!\w)', re.IGNORECASE)
_SUPERSCRIPTS = str.maketrans('⁰¹²³⁴⁵⁶⁷⁸⁹⁻', '0123456789-')


class UnreadableError(ValueError):
    """The text after a name is not a value."""


def parse_value(text: str, bare_word: bool = False) -> object:
    """The value ``text`` starts with: a number (10⁴, 2·10³, inf), true/false, 'quoted', [].

    ``bare_word``: an unquoted name is a string value too (`learning.mode: model`).
    """
    text = text.strip().replace('−', '-')
    quoted = re.match(r"""(['"])(.*?)\1""", text)
    if quoted:
        return quoted.group(2)
    if text.startswith('[]'):
        return ()
    word = re.match(r'(true|false)(?!\w)', text, re.IGNORECASE)
    if word:
        return word.group(1).lower() == 'true'
    power = _POWER.match(text)
    if power:
        return float(power.group(1) or 1.0) * 10.0 ** int(power.group(2).translate(_SUPERSCRIPTS))
    number = _FLOAT.match(text)
    if number:
        return float(number.group(0))
    inf = _INF.match(text)
    if inf:
        return -math.inf if inf.group(1) == '-' else math.inf
    if bare_word and re.fullmatch(r'[A-Za-z_]\w*', text):
        return text
    raise UnreadableError(text)


def same_value(stated: object, default: object) -> bool:
    """Whether a stated value is ``default`` (a number for a float, exactly otherwise)."""
    if isinstance(default, bool) or isinstance(stated, bool):
        return stated is default
    if isinstance(default, float) and isinstance(stated, float):
        return stated == default or math.isclose(stated, default, rel_tol=1e-12)
    return stated == default


def stated_defaults(text: str, known: Mapping[str, object]
                    ) -> Iterator[tuple[int, str, object | UnreadableError]]:
    """(line, name, stated value) of every default ``text`` names; see the module doc."""
    for m in _STATEMENT.finditer(text):
        name, assigned, the, says_default, rest = m.groups()
        line = text.count('\n', 0, m.start()) + 1
        if assigned is not None and says_default and (the or not rest.strip()):
            stated, given = assigned, True           # `name=value` (the default)
        elif says_default and rest.strip():
            stated, given = rest, False              # `name` / `name=x` (default value)
        elif assigned is None and name in known:
            stated, given = rest, False              # `name` (value)
        else:
            continue
        try:
            yield line, name, parse_value(stated, bare_word=given)
        except UnreadableError as exc:
            if says_default:
                yield line, name, exc                # "(default ..." that says no value
    yield from _table_defaults(text.splitlines())


def _cells(row: str) -> list[str]:
    return [cell.strip() for cell in row.strip().strip('|').split('|')]


def _table_defaults(lines: list[str]) -> Iterator[tuple[int, str, object | UnreadableError]]:
    """(line, name, value) of the rows of a table with a column headed 'default'."""
    for i in range(len(lines) - 1):
        if not (lines[i].lstrip().startswith('|') and re.match(r'\s*\|[\s:|-]+\|\s*$',
                                                               lines[i + 1])):
            continue
        header = [cell.lower() for cell in _cells(lines[i])]
        if 'default' not in header:
            continue
        column = header.index('default')
        row = i + 2
        while row < len(lines) and lines[row].lstrip().startswith('|'):
            cells = _cells(lines[row])
            name = re.search(r'`(' + _NAME + r')`', cells[0])
            if name and column < len(cells):
                try:
                    yield row + 1, name.group(1), parse_value(cells[column])
                except UnreadableError as exc:
                    yield row + 1, name.group(1), exc
            row += 1


def _looks_like_a_setting(name: str) -> bool:
    """Dotted, or a dotted setting's last part alone (an old flat name such as `eta`)."""
    return '.' in name or name in {n.rsplit('.', 1)[-1] for n in SETTING_DEFAULTS}


def problems(text: str, known: Mapping[str, object]) -> list[str]:
    """What in ``text`` disagrees with the defaults ``known`` (empty: nothing).

    A default stated for a name the code does not know counts when the name looks like a
    setting (a function's argument, `headings='auto'` (default), does not).
    """
    found = []
    for line, name, value in stated_defaults(text, known):
        if name not in known:
            if _looks_like_a_setting(name):
                found.append(f'line {line}: `{name}` is no setting the code has (a default '
                             'is stated for it)')
        elif isinstance(value, UnreadableError):
            found.append(f'line {line}: `{name}`: cannot read a value in {str(value)!r}')
        elif not same_value(value, known[name]):
            found.append(f'line {line}: `{name}` default {value!r} in the doc, '
                         f'{known[name]!r} in the code')
    return found


def bare_setting_names(text: str, known: Mapping[str, object]) -> list[str]:
    """Backticked names that are a dotted setting's last part alone (e.g. `eta`)."""
    leaves = {name.rsplit('.', 1)[1] for name in SETTING_DEFAULTS if '.' in name}
    found = []
    for line, content in enumerate(text.splitlines(), 1):
        for m in re.finditer(r'`([A-Za-z_][A-Za-z0-9_]*)\s*(?:[=:][^`]*)?`', content):
            if m.group(1) in leaves and m.group(1) not in known:
                found.append(f'line {line}: `{m.group(0)[1:-1]}`')
    return found


def known_names(doc: str) -> dict[str, object]:
    """The defaults ``doc`` is checked against."""
    known: dict[str, object] = dict(SETTING_DEFAULTS)
    if doc == 'reference.md':   # it documents the reference node's parameters too
        pytest.importorskip('rclpy')
        from adp_tracker.nodes.reference import PARAMS
        known.update({p.name: p.default for p in PARAMS})
    return known


@pytest.mark.parametrize('doc', CHECKED)
def test_every_default_a_doc_names_is_the_codes(doc):
    text = (DOCS / doc).read_text(encoding='utf-8')
    known = known_names(doc)
    assert problems(text, known) == []
    # the docs do state defaults this way (a parser that finds none would check nothing)
    assert len(list(stated_defaults(text, known))) >= 5


@pytest.mark.parametrize('doc', CHECKED)
def test_docs_name_settings_by_their_dotted_names(doc):
    text = (DOCS / doc).read_text(encoding='utf-8')
    assert bare_setting_names(text, known_names(doc)) == []


def test_the_defaults_fixed_in_issue_21_are_stated_and_checked():
    said = {name: value for doc in CHECKED for _, name, value in stated_defaults(
        (DOCS / doc).read_text(encoding='utf-8'), known_names(doc))}
    for name in ('robust.turn_headroom_share', 'robust.turn_headroom_share_off_path',
                 'robust.turn_headroom_off_path_m', 'robust.turn_steer_margin',
                 'finish.tolerance_m', 'finish.timeout_s', 'critic.eta', 'robust.slip_frame',
                 'stanley.cross_track_gain_1_s', 'pure_pursuit.lookahead_m'):
        assert name in said, name
    assert said['robust.turn_headroom_share'] == 0.75 and said['robust.slip_frame'] == 'body'
    assert said['robust.turn_headroom_share_off_path'] == 0.5
    assert said['robust.turn_headroom_off_path_m'] == 0.2


@pytest.mark.parametrize('text, wanted', [
    ('η = `critic.eta` (default 100 1/s)', []),
    ('η = `critic.eta` (default 20 1/s)', ['`critic.eta` default 20.0 in the doc, 100.0']),
    ('`critic.weight_norm_max` (default 10⁴)', []),
    ('`critic.weight_norm_max` (default 10³)', ['default 1000.0 in the doc']),
    ('`critic.adapt_error_norm_max` (default inf)', []),
    ('`robust.turn_steer_margin`·δmax (default 0.85)', []),   # not after the name: unread
    ('|δ| ≤ 0.85·δmax — `robust.turn_headroom_share` (default 0.85)', ['default 0.85 in']),
    ("`robust.slip_frame` (default 'world')", ["default 'world' in the doc, 'body'"]),
    ('`paper.apply_limits=true` (default false)', []),
    ('`learning.mode: measured` (the default)', ["default 'measured' in the doc, 'model'"]),
    ('`critic.q_diag` (default [])', []),
    ('`eta` (default 100)', ['`eta` is no setting the code has']),
    ('`critic.etta` (default 100)', ['`critic.etta` is no setting the code has']),
    ("`headings='auto'` (default) and `robust_adp` (default)", []),
    ('`finish.tolerance_m` (default about right)', ['cannot read a value']),
    ('`finish.tolerance_m` (0.2 m of the end)', ['default 0.2 in the doc, 0.1 in the code']),
    ('`finish.tolerance_m` (the end) and `robust.slip_frame` (body: ...)', []),
    ('| setting | default |\n|---|---|\n| `critic.xi` | 50 |\n| `critic.gamma` | 0.4 |',
     ['line 4: `critic.gamma` default 0.4 in the doc, 0.5 in the code']),
])
def test_the_checker_finds_a_drifted_default(text, wanted):
    found = problems(text, SETTING_DEFAULTS)
    assert len(found) == len(wanted), found
    for message, part in zip(found, wanted, strict=True):
        assert part in message, (message, part)


def test_the_checker_finds_a_bare_flat_name():
    assert bare_setting_names('with `eta` = 100 and `critic.xi`', {}) == ['line 1: `eta`']
    assert bare_setting_names('`lookahead_m=0.6` or `spacing_m`', {'spacing_m': 0.05}) == \
        ['line 1: `lookahead_m=0.6`']
