"""The rare "already registered" failure of the reliability tests (issue 12): two runs on one ROS domain cross-talk
(run B's env registers with run A's clock master, which refuses it: "participant "env" is already registered by
pid ..."; reproduced by starting two study-2 runs on one domain 9 s apart). Test sessions on one machine derived
their runs' domain ids from a per-session base plus fixed offsets, so two sessions' runs could share an id; now
every run of the tests leases its domain (iac_runtime.domain_lease) and two runs that prefer the same id get two ids.

Truth: determinism (the same scenario records the same payloads, docs/architecture.md "Determinism") -- two runs
that do not interfere record byte-identical bags (``/sim/status`` excepted: it carries wall-clock time).
"""
import pytest
from rosbags.highlevel import AnyReader

import reliability_tools as R
from reliability_tools import Run, bag_steps, domain

pytestmark = [pytest.mark.ros, pytest.mark.subprocess]


def payloads(bag):
    out = {}
    with AnyReader([bag]) as r:
        for c, t, raw in r.messages():
            if c.topic != '/sim/status':
                out.setdefault(c.topic, []).append((t, bytes(raw)))
    return out


def test_two_runs_preferring_the_same_domain_run_apart(tmp_path):
    sf = R.write_scenario(tmp_path / 'lv.yaml', R.lv_only(duration_s=1.0))
    a = Run(tmp_path / 'a', scenario=sf, duration=None, dom=domain(65))
    b = Run(tmp_path / 'b', scenario=sf, duration=None, dom=domain(65))     # started at once, same preference
    assert a.domain != b.domain
    (ca, _, ea), (cb, _, eb) = a.finish(), b.finish()
    assert (ca, cb) == (0, 0), (ea, eb)
    assert bag_steps(tmp_path / 'a' / 'bag', min_topics=2) == bag_steps(tmp_path / 'b' / 'bag', min_topics=2) == 101
    assert payloads(tmp_path / 'a' / 'bag') == payloads(tmp_path / 'b' / 'bag')
    # before the leases (both on one id), 3 of 3 tries failed: "env: registration refused by the clock master:
    # participant "env" is already registered by pid ...", "recorder: two messages on /clock stamped 0 ns", or
    # "step 0: no acknowledgement within 2 s from: recorder"
