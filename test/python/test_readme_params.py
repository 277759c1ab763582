"""The README's parameter tables against the nodes' YAML files (tools/readme_params.py): every
key of each node's config is in the table of that node's README section, with the YAML's
default, so the two cannot drift apart."""
import os
import re
import sys

import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, os.pardir, os.pardir))
sys.path.insert(0, os.path.join(REPO, 'tools'))

import readme_params  # noqa: E402


def _section(readme, node):
    """The text of README's '### node' section, up to the next ### or ## heading."""
    m = re.search(r'^### %s\n(.*?)(?=^##{1,2} )' % re.escape(node), readme, re.S | re.M)
    assert m, 'README has no "### %s" section' % node
    return m.group(1)


def _rows(section):
    """{parameter: default} of the Markdown table rows | `~name` | `default` | ... in a section."""
    return dict(re.findall(r'^\| `~([^`]+)` \| `([^`]*)` \|', section, re.M))


def test_every_yaml_key_is_in_its_nodes_readme_table_with_its_default():
    with open(os.path.join(REPO, 'README.md'), encoding='utf-8') as f:
        readme = f.read()
    problems = []
    for node, configs in readme_params.NODE_CONFIGS.items():
        table = _rows(_section(readme, node))
        for path, prefix in configs:
            with open(os.path.join(REPO, path), encoding='utf-8') as f:
                text = f.read()
            parsed = readme_params.parse_config(text)
            # the parser sees every key YAML itself sees (plus the commented-out optional ones)
            missing_in_parse = set(yaml.safe_load(text) or {}) - {row[0] for row in parsed}
            assert not missing_in_parse, '%s: keys the table generator missed: %s' % (path, missing_in_parse)
            for key, default, _, _ in parsed:
                name = prefix + key
                if name not in table:
                    problems.append('%s: ~%s (%s) is not in the README table' % (node, name, path))
                elif table[name] != default:
                    problems.append('%s: ~%s is `%s` in the README, `%s` in %s' % (node, name, table[name],
                                                                                  default, path))
    assert not problems, '\n'.join(problems + ['(tools/readme_params.py --update README.md rewrites the tables)'])


def test_no_readme_table_lists_a_parameter_its_yaml_lacks():
    with open(os.path.join(REPO, 'README.md'), encoding='utf-8') as f:
        readme = f.read()
    for node, configs in readme_params.NODE_CONFIGS.items():
        known = set()
        for path, prefix in configs:
            with open(os.path.join(REPO, path), encoding='utf-8') as f:
                known |= {prefix + row[0] for row in readme_params.parse_config(f.read())}
        extra = set(_rows(_section(readme, node))) - known
        assert not extra, '%s: the README lists parameters no YAML has: %s' % (node, sorted(extra))


def test_parser_on_a_known_file():
    text = '\n'.join([
        '# node: a header comment, then a blank line',
        '',
        '# --- section ---',
        '# Depth limits (m) of the points.',
        'min_depth: 0.5',
        'max_depth: 40.0',
        'speed_mps: 2.5          # the noise',
        'queue: 5                # messages; a queue',
        '# cache_dir: /path      # where the cache goes',
        'window_px: 3            # first line',
        '                        # and its continuation',
        'list: [1, 2]',
        'nested:',
        '  inner: 1',
    ])
    rows = readme_params.parse_config(text)
    assert rows == [
        ('min_depth', '0.5', 'm', 'Depth limits (m) of the points.'),
        ('max_depth', '40.0', 'm', 'Depth limits (m) of the points.'),
        ('speed_mps', '2.5', 'm/s', 'the noise'),
        ('queue', '5', 'messages', 'a queue'),
        ('cache_dir', 'unset', '', 'where the cache goes'),
        ('window_px', '3', 'px', 'first line and its continuation'),
        ('list', '[1, 2]', '', ''),
        ('nested', '', '', ''),
    ]
    table = readme_params.render_table(rows[:1], 'features/')
    assert table.splitlines()[2] == '| `~features/min_depth` | `0.5` | m | Depth limits (m) of the points. |'
