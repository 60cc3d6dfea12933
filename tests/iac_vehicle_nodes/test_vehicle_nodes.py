"""The vehicle nodes and the distance sensor construct from their participant configuration alone (the one
parameter config_file), subscribe and publish what their kind's ports declare, refuse a vehicle of another type and
refuse a clock master whose macro step is not the one they were configured for."""
import pytest

from node_testing import config_files, declared, endpoints, node_from_config

from iac_runtime.graph import ports_of
from iac_runtime.lockstep import ParticipantFailed
from iac_runtime.participants.config import read_config

pytestmark = pytest.mark.ros


@pytest.fixture(scope='module')
def files(tmp_path_factory):
    return config_files(tmp_path_factory.mktemp('vehicle_nodes'))


@pytest.mark.parametrize('name, module', [('lv', 'lv_node'), ('ac', 'ac_node'), ('cd', 'cd_node')])
def test_vehicle_node_constructs_from_its_config(files, name, module):
    import importlib
    mod = importlib.import_module(f'iac_vehicle_nodes.{module}')
    cfg = read_config(files[name])
    with node_from_config(mod.make_participant, name, files[name]) as node:
        assert declared(node) == {'config_file': str(files[name])}
        p = ports_of(cfg)
        assert endpoints(node) == (sorted(i.topic for i in p.inputs), sorted(o.topic for o in p.outputs))
        assert node.expected_dt_ns == cfg.dt_ns == 10_000_000
        assert list(node.core.x) == list(cfg.x0)


def test_vehicle_node_refuses_another_type(files):
    from iac_core.errors import ConfigError
    from iac_vehicle_nodes import lv_node
    with pytest.raises(ConfigError, match="vehicle 'ac' is of type ac, this executable runs type lv"):
        with node_from_config(lv_node.make_participant, 'ac', files['ac']):
            pass


def test_participant_refuses_a_clock_master_with_another_macro_step(files):
    """Failed before the check existed: the node took the master's dt without comparing."""
    from iac_vehicle_nodes import lv_node
    with node_from_config(lv_node.make_participant, 'lv', files['lv']) as node:
        with pytest.raises(ParticipantFailed, match='macro step mismatch: lv is configured for 10000000 ns, the clock '
                                                    'master runs 20000000 ns'):
            node._start(20_000_000, 5)


def test_distance_sensor_constructs_from_its_config(files):
    from iac_vehicle_nodes import distance_sensor
    with node_from_config(distance_sensor.make_participant, 'lv_cd_distance', files['lv_cd_distance']) as node:
        assert declared(node) == {'config_file': str(files['lv_cd_distance'])}
        assert endpoints(node) == (['/cd/state', '/lv/state'], ['/sensors/lv_cd_distance'])
