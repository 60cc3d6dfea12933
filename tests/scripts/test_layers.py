"""The house rules of the package layout (docs/architecture.md, "Packages and the import direction"):

* every import of every package's modules goes one way: core <- config <- runtime / analysis <- nodes, guidance;
* no shared package imports a node package;
* every package.xml lists the ROS packages and project packages its modules import;
* the ROS-free modules (iac_core, iac_scenario, iac_analysis, iac_runtime.participants, the wire-format modules and
  the run plan / supervisor that run_sim uses) import with rclpy (and the ROS message packages) made unimportable;
* no module of the removed iac_sim package is importable (a stale install would mask a missing module).

Truth: the modules' own import statements (read with ``ast``), and a fresh interpreter with the ROS modules blocked.
"""
import ast
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / 'ros_ws' / 'src'
PROJECT = ('iac_core', 'iac_scenario', 'iac_analysis', 'iac_runtime', 'iac_guidance', 'iac_env_node',
           'iac_vehicle_nodes', 'iac_cable_node', 'iac_interfaces', 'iac_campaign')
# the project packages each package may import (besides itself); the direction of docs/architecture.md
ALLOWED = {
    'iac_core': set(),
    'iac_scenario': {'iac_core'},
    'iac_analysis': {'iac_core'},
    'iac_campaign': {'iac_core', 'iac_scenario', 'iac_analysis'},
    'iac_runtime': {'iac_core', 'iac_scenario', 'iac_analysis', 'iac_interfaces'},
    'iac_guidance': {'iac_core', 'iac_runtime', 'iac_interfaces'},
    'iac_env_node': {'iac_core', 'iac_runtime', 'iac_interfaces'},
    'iac_vehicle_nodes': {'iac_core', 'iac_runtime', 'iac_interfaces'},
    'iac_cable_node': {'iac_core', 'iac_runtime', 'iac_interfaces'},
}
# third-party modules allowed per package (ROS message packages are checked against package.xml instead)
THIRD_PARTY = {
    'iac_core': {'numpy', 'scipy', 'yaml'},
    'iac_scenario': {'yaml'},
    'iac_analysis': {'numpy', 'scipy', 'yaml', 'matplotlib', 'rosbags', 'ament_index_python'},
    'iac_campaign': {'numpy', 'scipy', 'yaml', 'matplotlib', 'dask'},
}
ROS_PACKAGES = {'rclpy', 'rcl_interfaces', 'std_msgs', 'geometry_msgs', 'visualization_msgs', 'diagnostic_msgs',
                'rosgraph_msgs', 'builtin_interfaces', 'rosidl_parser', 'ament_index_python'}
# package.xml keys of the Python libraries (rosdep names)
PY_KEYS = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
           'matplotlib': 'python3-matplotlib', 'dask': 'python3-dask'}
STDLIB = set(sys.stdlib_module_names)


def imports(pkg):
    """{top-level module imported by any module of ros_ws/src/<pkg>/<pkg>/} (absolute imports only)."""
    out = {}
    for f in sorted((SRC / pkg / pkg).rglob('*.py')):
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for n in names:
                out.setdefault(n.split('.')[0], set()).add(f.relative_to(SRC).as_posix())
    return out


@pytest.mark.parametrize('pkg', sorted(ALLOWED))
def test_imports_go_one_way(pkg):
    got = imports(pkg)
    bad = {m: sorted(w) for m, w in got.items() if m in PROJECT and m != pkg and m not in ALLOWED[pkg]}
    assert not bad, f'{pkg} imports packages above it or beside it: {bad}'
    if pkg in THIRD_PARTY:
        other = {m: sorted(w) for m, w in got.items()
                 if m not in STDLIB and m not in PROJECT and m not in THIRD_PARTY[pkg]}
        assert not other, f'{pkg} must stay ROS-free, imports {other}'


@pytest.mark.parametrize('pkg', sorted(ALLOWED))
def test_package_xml_lists_what_the_package_imports(pkg):
    deps = {e.text.strip() for e in ET.parse(SRC / pkg / 'package.xml').getroot()
            if e.tag in ('exec_depend', 'depend', 'build_depend')}
    need = set()
    for m in imports(pkg):
        if m == pkg:
            continue
        if m in PROJECT or m in ROS_PACKAGES:
            need.add(m)
        elif m in PY_KEYS:
            need.add(PY_KEYS[m])
    missing = sorted(need - deps)
    assert not missing, f'{pkg}/package.xml does not list {missing}'


# The ROS-free modules: importable with rclpy, DDS and every ROS message package blocked (a later batch mode and a
# laptop with only rosbags use them).
ROS_FREE = ('iac_core.assembly', 'iac_core.config', 'iac_scenario.loader', 'iac_analysis.bagio', 'iac_analysis.metrics',
            'iac_analysis.plots', 'iac_analysis.compare', 'iac_analysis.typestore', 'iac_runtime.wire',
            'iac_runtime.ports', 'iac_runtime.graph', 'iac_runtime.participants.config',
            'iac_runtime.participants.codec', 'iac_runtime.params', 'iac_runtime.supervisor',
            'iac_runtime.participants.vehicle', 'iac_runtime.participants.cable',
            'iac_runtime.participants.env', 'iac_runtime.participants.sensor', 'iac_runtime.participants.guidance',
            'iac_runtime.monolithic_bag', 'iac_guidance.law', 'iac_campaign.spec', 'iac_campaign.sampling',
            'iac_campaign.stats', 'iac_campaign.engine', 'iac_campaign.plots')
BLOCK = ('rclpy', 'rcl_interfaces', 'iac_interfaces', 'rosidl_parser', 'rosidl_runtime_py', 'std_msgs',
         'geometry_msgs', 'visualization_msgs', 'diagnostic_msgs', 'rosgraph_msgs', 'builtin_interfaces')


@pytest.mark.subprocess
def test_ros_free_modules_import_without_ros():
    code = (f'import sys\nfor m in {BLOCK!r}:\n    sys.modules[m] = None\n'
            f'import importlib\nfor m in {ROS_FREE!r}:\n    importlib.import_module(m)\n'
            f'bad = sorted(m for m in sys.modules if m.split(".")[0] in {BLOCK!r} and sys.modules[m] is not None)\n'
            'assert not bad, bad\nprint("ok")\n')
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == 'ok', r.stderr[-2000:]


def test_no_iac_sim_left():
    """The split package is gone: nothing imports it, and it does not import (a stale install would mask a
    module that no longer exists; scripts/iac_setup.py removes such installs)."""
    import importlib.util
    assert importlib.util.find_spec('iac_sim') is None
    for pkg in ALLOWED:
        assert 'iac_sim' not in imports(pkg), pkg
