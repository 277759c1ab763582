#!/usr/bin/python3
"""The README's parameter tables, read from the nodes' commented YAML files (config/).

  tools/readme_params.py config/NODE.yaml [--prefix features/]   prints NODE's table (Markdown)
  tools/readme_params.py --update README.md      rewrites every table between the markers
      <!-- params config/NODE.yaml [PREFIX] -->  and  <!-- end params -->

Each top-level key of the file is a row: name, default (as written; "unset" for a key that
is only shown commented out, such as `# map: /path/to/bundle`), unit and meaning. The meaning
is the key's trailing comment (with its continuation lines), or else the comment block just
above it; a key without either shares the block of the group it belongs to (the lines up to
the previous blank line). The unit comes from the key's suffix (_m, _s, _px ...), else from
the comment's first word or first parenthesis. test_readme_params.py checks that every key
of every node's YAML is in the README table of that node.
"""
import os
import re
import sys

# The nodes' parameter files; features.yaml is loaded into ~features/ of both nodes that cut features.
NODE_CONFIGS = {
    'map_server': [('config/map_server.yaml', ''), ('config/features.yaml', 'features/')],
    'stereo_depth': [('config/stereo_depth.yaml', '')],
    'visual_odometry': [('config/visual_odometry.yaml', '')],
    'topview_builder': [('config/topview_builder.yaml', ''), ('config/features.yaml', 'features/')],
    'pf_localizer': [('config/pf_localizer.yaml', '')],
    'cloud_mapper': [('config/cloud_mapper.yaml', '')],
}
_KEY = re.compile(r'^([a-zA-Z_][a-zA-Z0-9_]*):\s*(\[[^\]]*\]|"[^"]*"|\S+)?\s*(?:#\s?(.*))?$')
_COMMENTED_KEY = re.compile(r'^#\s?([a-z_][a-z0-9_]*):\s*(\[[^\]]*\]|\S+)\s*(?:#\s?(.*))?$')
_SUFFIX_UNITS = (('_mps', 'm/s'), ('_m2', 'm^2'), ('_ms', 'ms'), ('_px', 'px'), ('_deg', 'deg'),
                 ('_rad', 'rad'), ('_m', 'm'), ('_s', 's'))
_UNIT = r'(m/s|m\^2|rad\^2|m|s|ms|px|rad|deg|%|grey levels?|messages|Hz)'
_LEADING_UNIT = re.compile(r'^%s(?=[;,:.)\s]|$)' % _UNIT)
_PAREN_UNIT = re.compile(r'\(%s[,;)\s]' % _UNIT)


def unit_of(key, meaning):
    for suffix, unit in _SUFFIX_UNITS:
        if key.endswith(suffix):
            return unit
    for pattern in (_LEADING_UNIT, _PAREN_UNIT):
        m = pattern.search(meaning)
        if m:
            return m.group(1)
    return ''


def _is_section(comment):
    return comment.startswith('---')


def parse_config(text):
    """[(key, default, unit, meaning)] of a commented YAML's top-level keys, in file order."""
    rows, block, shared, last = [], [], '', None
    for raw in text.splitlines():
        line = raw.rstrip()
        if not line.strip():
            block, shared, last = [], '', None
            continue
        if line.startswith(' ') and line.strip().startswith('#') and last is not None:
            rows[last][3] = (rows[last][3] + ' ' + line.strip()[1:].strip()).strip()  # a trailing comment goes on
            continue
        commented = _COMMENTED_KEY.match(line)
        key = _KEY.match(line) if not line.startswith('#') else None
        if line.startswith('#') and not commented:
            comment = line[1:].strip()
            if not _is_section(comment):
                block.append(comment)
            last = None
            continue
        if not (key or commented):
            continue  # a nested line of a mapping or list value
        m = key or commented
        name, value, trailing = m.group(1), m.group(2), (m.group(3) or '').strip()
        own = ' '.join(block)
        block = []
        if own:
            shared = own
        # the block above a key is its own; the keys after it without a comment of their own
        # share it (p1, p2), until a key with a trailing comment ends the group
        meaning = trailing or own or shared
        if trailing:
            shared = ''
        default = 'unset' if commented else (value if value is not None else '')
        unit = unit_of(name, meaning)
        if unit and re.match(r'%s[;,:]\s' % re.escape(unit), meaning):
            meaning = meaning[len(unit) + 1:].strip()  # "m; ahead of ..." -> the unit has its own column
        rows.append([name, default, unit, meaning])
        last = len(rows) - 1
    return [tuple(r) for r in rows]


def _cell(text):
    return text.replace('|', '\\|')


def render_table(rows, prefix=''):
    lines = ['| Parameter | Default | Unit | Meaning |', '|---|---|---|---|']
    for key, default, unit, meaning in rows:
        lines.append('| `~%s%s` | `%s` | %s | %s |' % (prefix, key, _cell(default), unit, _cell(meaning)))
    return '\n'.join(lines)


_MARKED = re.compile(r'(<!-- params (\S+)(?: (\S+))? -->\n)(.*?)(<!-- end params -->)', re.S)


def update_readme(text, root):
    """The README text with every marked table regenerated from its YAML (paths from root)."""
    def table(m):
        with open(os.path.join(root, m.group(2)), encoding='utf-8') as f:
            rows = parse_config(f.read())
        return m.group(1) + render_table(rows, m.group(3) or '') + '\n' + m.group(5)
    return _MARKED.sub(table, text)


def main(argv):
    if len(argv) == 3 and argv[1] == '--update':
        path = argv[2]
        with open(path, encoding='utf-8') as f:
            text = f.read()
        new = update_readme(text, os.path.dirname(os.path.abspath(path)))
        if new != text:
            with open(path + '.tmp', 'w', encoding='utf-8') as f:
                f.write(new)
            os.replace(path + '.tmp', path)
        print('readme_params: %s %s' % (path, 'updated' if new != text else 'already up to date'))
        return 0
    if len(argv) not in (2, 4) or (len(argv) == 4 and argv[2] != '--prefix'):
        print('usage: ' + __doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    try:
        with open(argv[1], encoding='utf-8') as f:
            text = f.read()
    except OSError as e:
        print('readme_params: %s: %s' % (argv[1], e.strerror or e), file=sys.stderr)
        return 2
    print(render_table(parse_config(text), argv[3] if len(argv) == 4 else ''))
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
