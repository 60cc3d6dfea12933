"""play_bag.py stops cleanly on Ctrl-C while it is replaying (exit 130, 'play_bag: interrupted', no traceback).

Before, a SIGINT that landed while play_bag was inside a publish or a deserialization ended in a traceback (exit 1):
rclpy's signal handler had shut the context down ("Failed to publish: publisher's context is invalid"), or the
asynchronous KeyboardInterrupt surfaced inside a pybind11 call ("Unable to convert function return value").
A race: measured before the fix 2 of 12 SIGINTs sent right after a replay pass at load ~10-20 (and in 2 of 2
stress runs, test_isolation), 0 of 24 on an idle machine -- this test guards against its return and shows it under
load. Truth: the CLI contract in play_bag's docstring ("Ctrl-C stops cleanly (exit code 130)").
"""
import os
import select
import signal
import subprocess
import sys
import time

import pytest

from reliability_tools import ROOT, domain
from iac_runtime.domain_lease import acquire as acquire_domain

pytestmark = [pytest.mark.ros, pytest.mark.subprocess]
TRIES = 8           # a SIGINT right after a pass: the next pass's burst of publishes at t = 0 is then under way


def test_ctrl_c_while_replaying_exits_130_without_a_traceback(tmp_path):
    from iac_analysis.synthetic import SyntheticTruth, write_synthetic_bag
    bag = tmp_path / 'bag'
    write_synthetic_bag(bag, SyntheticTruth(duration_s=2.0))
    bad = []
    with acquire_domain(preferred=domain(68)) as lease:
        for i in range(TRIES):
            p = subprocess.Popen([sys.executable, str(ROOT / 'scripts' / 'play_bag.py'), str(bag), '--loop',
                                  '--rate', '1', '--domain-id', str(lease.domain)],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
            try:
                end = time.monotonic() + 120
                line = ''
                while not line.startswith('play_bag: published') and time.monotonic() < end:
                    assert p.poll() is None, p.communicate()[1]
                    if select.select([p.stdout], [], [], 1.0)[0]:
                        line = p.stdout.readline()
                assert line.startswith('play_bag: published'), line
                p.send_signal(signal.SIGINT)
                out, err = p.communicate(timeout=60)
            finally:
                if p.poll() is None:
                    os.killpg(p.pid, signal.SIGKILL)
            if p.returncode != 130 or 'Traceback' in err or not out.rstrip().endswith('play_bag: interrupted'):
                bad.append((i, p.returncode, err[-400:]))
    assert bad == [], bad
