"""
Regenerate (or check) docs/reproduction.md: every chapter-6 table of the thesis beside ours.

The document is a fixed text with generated sections between ``<!-- begin NAME -->`` and
``<!-- end NAME -->`` markers; this tool recomputes the sections and either writes them into
the document or, with ``--check``, fails (exit status 1) when the committed text differs from
a fresh run. Everything is seeded, so a fresh run reproduces the committed numbers exactly,
on any x86-64 machine: NumPy's AVX-512 kernels are left out (``PORTABLE_NUMPY``).
The sections live in ``repro_traj.py`` (Tables 6.14, 6.16-6.19) and ``repro_paths.py``
(Tables 6.8-6.10), the analyses in ``thesis_analysis.py``, ``objective_search.py`` and
``path_analysis.py``, the thesis' numbers in ``thesis_data.py``.

Examples (from the repository root)::

    .venv/bin/python tools/reproduce.py                       # rewrite every section
    .venv/bin/python tools/reproduce.py --check               # CI: the doc is current
    .venv/bin/python tools/reproduce.py --check --sections case3 d1d2 cylinder paraboloid
"""
import argparse
import difflib
import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, 'tools'))
#: NumPy's CPU targets left out, on every machine, before NumPy is imported. On a machine with
#: AVX-512 NumPy picks kernels whose last bits differ from the AVX2 ones, and the optimisers
#: carry that into the tables' digits: on an AMD EPYC with AVX-512, 5 of the 18 sections
#: differed from the committed document (made on a machine without it), up to "none found"
#: for a run that found one; with these left out all 18 matched. OpenBLAS's kernel choice
#: (OPENBLAS_CORETYPE) changed nothing.
PORTABLE_NUMPY = 'X86_V4 AVX512_ICL AVX512_SPR'
os.environ.setdefault('NPY_DISABLE_CPU_FEATURES', PORTABLE_NUMPY)

import numpy as np  # noqa: E402
import path_analysis as pa  # noqa: E402
import repro_paths  # noqa: E402
import repro_traj  # noqa: E402
from repro_common import Context, fmt  # noqa: E402
from thesis_data import TABLE_6_10_GA_D  # noqa: E402

DOC = os.path.join(ROOT, 'docs', 'reproduction.md')


def section_paraboloid(ctx):
    """Render the sphere and cube paraboloid of Tables 6.8-6.10 (d1, d2), read off and tested."""
    out = ["d2 on the case-3 line (`path_analysis.line_d2_forms`; Table 6.10's GA rows; x' = x "
           "varies, y' and z' are fixed; z' of the line in the 3D-axis frame = "
           f'{pa.line_height():.4f} cm), least squares over the four points:', '',
           '| obstacle | form of d2 | parameters | worst abs(residual) [cm] |',
           '|---|---|---|---|']
    for obstacle in ('sphere', 'cube'):
        d2 = np.array(TABLE_6_10_GA_D[obstacle])[:, 1]
        for name, (par, res) in pa.line_d2_forms(d2).items():
            out.append(f'| {obstacle} | {name} | {fmt(par, 6)} | {np.abs(res).max():.2g} |')
    out += ['', "The four branches left by |d1| = abs(y' − y_D) and abs(y' − y_F) = a "
            '(`path_analysis.fit_case3_paraboloid`; the line on either side of the directrix '
            'and of the focus), each with its vertex radius r_v = L − y_V and the radius r_t of '
            'the sphere whose tangent points (Eq. 4.5) give its p (`tangent_radius_for`; "-" '
            'when p ≤ 0):', '',
            '| obstacle | line, directrix | line, focus | r_v | p | r_t |',
            '|---|---|---|---|---|---|']
    for obstacle in ('sphere', 'cube'):
        for b in pa.fit_case3_paraboloid(TABLE_6_10_GA_D[obstacle]):
            r_t = '-' if np.isnan(b['tangent_radius']) else f'{b["tangent_radius"]:.4f}'
            out.append(f'| {obstacle} | {b["directrix side"]} | {b["focus side"]} | '
                       f'{b["vertex_radius"]:.4f} | {b["p"]:.4f} | {r_t} |')
    out += ['', "The convention (`path_analysis.THESIS_PARABOLOID`, `thesis_distances`: d1 = "
            "abs(y' − y_D), d2 = sqrt(x'² + (y' − y_F)²) + z') at the four case-3 points against "
            "Table 6.10's GA columns:", '',
            '| obstacle | r_v, r_t | d1 | d2 | worst difference d1, d2 |', '|---|---|---|---|---|']
    for obstacle in ('sphere', 'cube'):
        thesis = np.array(TABLE_6_10_GA_D[obstacle])
        radii = pa.THESIS_PARABOLOID[obstacle]
        d1, d2 = pa.thesis_distances(pa.case3_points(), pa.CENTRE, *radii)
        out.append(f'| {obstacle} | {radii[0]:g}, {radii[1]:g} | {fmt(d1, 7)} (thesis '
                   f'{fmt(thesis[:, 0], 7)}) | {fmt(d2, 6)} (thesis {fmt(thesis[:, 1], 6)}) | '
                   f'{np.abs(d1 - thesis[:, 0]).max():.1e}, '
                   f'{np.abs(d2 - thesis[:, 1]).max():.1e} |')
    fixed = {key: list(rows) for key, rows in pa.paraboloid_rows('cube').items()
             if key == (2, 'ga')}
    fixed[(2, 'ga')][2] = (12.5121,) + tuple(fixed[(2, 'ga')][2][1:])
    variants = [('cube', (7.0, 11.0), 'signed', None, "7, 11; + z' (the thesis')"),
                ('cube', (7.0, 11.0), 'signed', fixed,
                 "7, 11; + z'; Table 6.9 GA step 3 objective read 12.5121"),
                ('cube', (7.0, 11.0), 'abs', None, "7, 11; + abs(z')"),
                ('cube', (7.0, 11.0), 'euclidean', None, '7, 11; Euclidean (Eq. 5.8)'),
                ('cube', (np.sqrt(75.0),) * 2, 'signed', None,
                 "8.66, 8.66 (circumscribed, §4.2); + z'"),
                ('cube', (7.0, 7.0), 'signed', None, "7, 7 (the sphere's); + z'"),
                ('sphere', (7.0, 7.0), 'signed', None, "7, 7; + z' (the thesis')"),
                ('sphere', (7.0, 7.0), 'euclidean', None, '7, 7; Euclidean (Eq. 5.8)'),
                ('sphere', (7.0, 11.0), 'signed', None, "7, 11 (the cube's); + z'")]
    for obstacle in ('cube', 'sphere'):             # the other branch with p > 0
        for b in pa.fit_case3_paraboloid(TABLE_6_10_GA_D[obstacle]):
            if b['p'] > 0 and abs(b['vertex_radius'] - pa.THESIS_PARABOLOID[obstacle][0]) > 0.01:
                radii = (b['vertex_radius'], b['tangent_radius'])
                variants.append((obstacle, radii, 'signed', None,
                                 f"{radii[0]:.4g}, {radii[1]:.4g} (the other branch, "
                                 f"{b['directrix side']}); + z'"))
    out += ['', 'Test on Tables 6.8 and 6.9 (cases 1 and 2, FMA, PSO, GA; not used in the fit): '
            "each printed row gives four equations for its point's three coordinates "
            "(`path_analysis.reconstruct_paraboloid_rows`, chained from the case's start, "
            'objective = distance + 1 cm); worst abs(residual) over the four steps and the four '
            'equations [cm]:', '',
            '| obstacle | r_v, r_t; d2 | case 1: FMA, PSO, GA | case 2: FMA, PSO, GA |',
            '|---|---|---|---|']
    for obstacle, radii, z_term, rows, label in variants:
        res = pa.reconstruct_paraboloid_rows(obstacle, radii, z_term, rows)
        cells = [', '.join(f'{np.abs(res[(case, alg)][1]).max():.2g}' if (case, alg) in res
                           else '-' for alg in ('fma', 'pso', 'ga')) for case in (1, 2)]
        out.append(f'| {obstacle} | {label} | {cells[0]} | {cells[1]} |')
    return out


SECTIONS = {**repro_traj.SECTIONS, **repro_paths.SECTIONS, 'paraboloid': section_paraboloid}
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
