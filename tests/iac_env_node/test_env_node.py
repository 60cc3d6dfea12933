"""The environment node constructs from its participant configuration alone (the one parameter config_file) and
serves the vehicles and point requesters it lists."""
import pytest

from node_testing import config_files, declared, endpoints, node_from_config

pytestmark = pytest.mark.ros


def test_env_node_constructs_from_its_config(tmp_path):
    from iac_env_node import env_node
    files = config_files(tmp_path)
    with node_from_config(env_node.make_participant, 'env', files['env']) as node:
        assert declared(node) == {'config_file': str(files['env'])}
        assert endpoints(node) == (['/ac/state', '/cable/env_request', '/cd/state', '/lv/state'], ['/env/sample'])
        assert node.core.requesters == ['lv', 'ac', 'cd', 'cable']
