"""Test-run wide settings: DDS discovery stays on loopback, and each test run gets its own ROS domain
so parallel runs on one machine cannot cross-talk (see docs/architecture.md, "Isolation").

The tests mirror the package tree (``tests/<package>/``, ``tests/scripts/``); shared helpers live in
``tests/support/`` (on ``sys.path`` for every test module)."""
import os
import sys
from pathlib import Path

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
sys.path.insert(0, str(Path(__file__).resolve().parent / 'support'))

from iac_runtime.dds_profile import ENV_INTERFACES, ENV_MULTI_HOST, ENV_PEERS  # noqa: E402
from iac_runtime.dds_profile import apply as _apply_dds_profile  # noqa: E402
from iac_runtime.domain_lease import acquire as _acquire_domain  # noqa: E402

# The session's ROS domain: $ROS_DOMAIN_ID (else 1 + pid % 100; 0 is everyone's default) if no other session on this
# machine holds its lease, else the first free id (iac_runtime.domain_lease); held until the session ends. Runs of the
# script tests lease their own domains too (reliability_tools.Run).
_SESSION_DOMAIN = _acquire_domain(preferred=int(os.environ.get('ROS_DOMAIN_ID') or 1 + os.getpid() % 100))
os.environ['ROS_DOMAIN_ID'] = str(_SESSION_DOMAIN.domain)

for _v in (ENV_MULTI_HOST, ENV_INTERFACES, ENV_PEERS):   # the tests run loopback only (test_multi_host sets its own)
    os.environ.pop(_v, None)
_apply_dds_profile()   # the runtime's loopback-only DDS profile for in-process rclpy and every child process

