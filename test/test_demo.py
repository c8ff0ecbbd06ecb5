"""The closed-loop demo end to end, and the figures it writes."""
import os

import pytest

from rpc_planning.cli.demo import run_demo

pytestmark = pytest.mark.ros
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def check_png(path, min_bytes=15000):
    with open(path, 'rb') as stream:
        head = stream.read(8)
    assert head == b'\x89PNG\r\n\x1a\n', path
    assert os.path.getsize(path) >= min_bytes, (path, os.path.getsize(path))


def test_demo_writes_mcap_metadata_and_figures(tmp_path):
    summary = run_demo('case3_cube', str(tmp_path), then_t5=False, log=lambda *a: None)
    assert summary['plans'][0]['status'] == 'OK'
    assert os.path.getsize(summary['mcap']) > 1000 and os.path.exists(summary['metadata'])
    assert summary['tracking'], 'no tracking-error report recorded'
    for path in summary['figures'].values():
        check_png(path)


@pytest.mark.parametrize('name', ['tracking.png', 'trajectory.png', 'path3d.png'])
def test_committed_figures(name):
    check_png(os.path.join(ROOT, 'docs', 'img', name))
