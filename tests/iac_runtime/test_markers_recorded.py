"""Runs of every mode record visualization_msgs/MarkerArray of the vehicles and the cable on /viz/markers (every 10th
step) in
the local east-north-up frame ``iac_ltp_enu`` at the first vehicle's step-0 position, so a 3D viewer fed by
play_bag.py shows the maneuver. Truth: the recorded vehicle states of the same steps, mapped into that frame by
iac_runtime.markers.LocalTangentPlane (checked against geodetic increments in tests/iac_runtime/test_markers.py)."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from iac_runtime.markers import FRAME_ID, LocalTangentPlane

pytestmark = [pytest.mark.ros, pytest.mark.subprocess]

ROOT = Path(__file__).resolve().parents[2]
EVERY = 10                 # the recorder's default for scenario runs (iac_runtime.supervisor.make_plan)
POS_TOL_M = 1e-6           # float64 ENU rotation of ~6.4e6 m vectors: rounding ~1e-9 m; points are float64


@pytest.mark.parametrize('mode, extra', [('single', []),
                                         ('monolithic', ['--set', 'cable.model=rigid'])])  # rigid: a fast reference
def test_markers_follow_the_recorded_states(tmp_path, mode, extra):
    out = tmp_path / 'run'
    r = subprocess.run([sys.executable, str(ROOT / 'scripts' / 'run_sim.py'), '--scenario', 'study2_formation',
                        '--out', str(out), '--mode', mode, '--duration', '0.3', '--no-progress', *extra],
                       capture_output=True, text=True, timeout=300, env=dict(os.environ))
    assert r.returncode == 0, r.stderr[-2000:]
    states, markers = {}, {}
    with AnyReader([out / 'bag']) as reader:
        for c, t, raw in reader.messages():
            if c.topic in ('/lv/state', '/ac/state', '/cd/state'):
                m = reader.deserialize(raw, c.msgtype)
                states.setdefault(t, {})[m.name] = np.array([m.position_ecef.x, m.position_ecef.y,
                                                             m.position_ecef.z])
            elif c.topic == '/viz/markers':
                markers[t] = reader.deserialize(raw, c.msgtype)
    steps = sorted(states)
    assert sorted(markers) == steps[::EVERY]
    ltp = LocalTangentPlane.at(states[steps[0]]['lv'])
    for t, arr in markers.items():
        assert {m.header.frame_id for m in arr.markers} == {FRAME_ID}
        spheres = {m.text or m.ns + str(m.id): m for m in arr.markers if m.ns == 'vehicles'}
        assert len(spheres) == 3
        for m in spheres.values():
            p = np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])
            assert any(np.linalg.norm(p - ltp.position(r_)) < POS_TOL_M for r_ in states[t].values())
        cable = [m for m in arr.markers if m.ns == 'cable']
        assert len(cable) == 1 and len(cable[0].points) >= 2
