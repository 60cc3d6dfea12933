"""Test-run wide settings: DDS discovery stays on loopback, and each test run gets its own ROS domain
so parallel runs on one machine cannot cross-talk (see docs/architecture.md, "Isolation").

The tests mirror the package tree (``tests/<package>/``, ``tests/scripts/``); shared helpers live in
``tests/support/`` (on ``sys.path`` for every test module)."""
import os
import sys
from pathlib import Path

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
# Fast DDS on Linux supports domain ids 0..101 with default ports; 0 is everyone's default, so avoid it.
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
sys.path.insert(0, str(Path(__file__).resolve().parent / 'support'))
