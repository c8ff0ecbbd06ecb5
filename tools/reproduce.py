"""
Regenerate (or check) docs/reproduction.md: every chapter-6 table of the thesis beside ours.

The document is a fixed text with generated sections between ``<!-- begin NAME -->`` and
``<!-- end NAME -->`` markers; this tool recomputes the sections and either writes them into
the document or, with ``--check``, fails (exit status 1) when the committed text differs from
a fresh run. Everything is seeded, so a fresh run reproduces the committed numbers exactly.
The sections live in ``repro_traj.py`` (Tables 6.14, 6.16-6.19) and ``repro_paths.py``
(Tables 6.8-6.10), the analyses in ``thesis_analysis.py``, ``objective_search.py`` and
``path_analysis.py``, the thesis' numbers in ``thesis_data.py``.

Examples (from the repository root)::

    .venv/bin/python tools/reproduce.py                       # rewrite every section
    .venv/bin/python tools/reproduce.py --check               # CI: the doc is current
    .venv/bin/python tools/reproduce.py --check --sections table_6_16 joint45 case3 d1d2 g4
"""
import argparse
import difflib
import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, 'tools'))

import repro_paths  # noqa: E402
import repro_traj  # noqa: E402
from repro_common import Context  # noqa: E402

DOC = os.path.join(ROOT, 'docs', 'reproduction.md')
SECTIONS = {**repro_traj.SECTIONS, **repro_paths.SECTIONS}
MARK = re.compile(r'<!-- begin (\w+) -->\n(.*?)<!-- end \1 -->', re.S)


def render(names):
    """Fresh text of the named sections, {name: text}."""
    ctx = Context()
    return {name: '\n'.join(SECTIONS[name](ctx)) + '\n' for name in names}


def main(argv=None):
    parser = argparse.ArgumentParser(
        description='Regenerate or check docs/reproduction.md (thesis chapter 6 vs ours).',
        epilog='Sections: ' + ', '.join(SECTIONS))
    parser.add_argument('--check', action='store_true',
                        help='do not write; exit 1 if the committed sections differ from a '
                             'fresh run (prints a diff)')
    parser.add_argument('--sections', nargs='+', choices=list(SECTIONS), metavar='NAME',
                        help='only these sections (default: all)')
    parser.add_argument('--doc', default=DOC, help='document path (default: %(default)s)')
    args = parser.parse_args(argv)
    names = args.sections or list(SECTIONS)
    with open(args.doc, encoding='utf-8') as stream:
        text = stream.read()
    committed = {m.group(1): m.group(2) for m in MARK.finditer(text)}
    missing = [n for n in names if n not in committed]
    if missing:
        print(f'{args.doc} has no markers for section(s) {missing}; add '
              '"<!-- begin NAME -->" / "<!-- end NAME -->" lines', file=sys.stderr)
        return 2
    fresh = render(names)
    if args.check:
        stale = [n for n in names if fresh[n] != committed[n]]
        for n in stale:
            sys.stdout.writelines(difflib.unified_diff(
                committed[n].splitlines(True), fresh[n].splitlines(True),
                f'committed:{n}', f'fresh:{n}'))
        print(f'stale sections: {stale}' if stale else f'up to date: {names}')
        return 1 if stale else 0
    text = MARK.sub(lambda m: f'<!-- begin {m.group(1)} -->\n'
                    f'{fresh.get(m.group(1), m.group(2))}<!-- end {m.group(1)} -->', text)
    with open(args.doc, 'w', encoding='utf-8') as stream:
        stream.write(text)
    print(f'wrote {args.doc}: {names}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
