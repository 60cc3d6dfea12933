"""The cable node constructs from its participant configuration alone: the model rebuilt from the assembled data
(no second equilibrium), the ports of its kind, the one parameter config_file."""
import numpy as np
import pytest

from node_testing import config_files, declared, endpoints, node_from_config

from iac_runtime.participants.config import read_config

pytestmark = pytest.mark.ros


def test_cable_node_constructs_from_its_config(tmp_path):
    from iac_cable_node import cable_node
    files = config_files(tmp_path, 'study2_formation', ())
    cfg = read_config(files['cable'])
    with node_from_config(cable_node.make_participant, 'cable', files['cable']) as node:
        assert declared(node) == {'config_file': str(files['cable'])}
        assert endpoints(node) == (['/ac/state', '/cd/state', '/env/sample'],
                                   ['/cable/env_request', '/cable/force', '/cable/state', '/cable/status'])
        assert np.array_equal(node.core.cable.get_state(), np.array(cfg.state0)) and node.core.model == 'modal_beam'
