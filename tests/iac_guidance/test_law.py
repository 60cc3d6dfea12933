"""The guidance API (iac_guidance.law): plugins and their parameters are checked once, before anything runs."""
import pytest

from iac_core.errors import ScenarioError
from iac_guidance.law import check_guidance
from iac_scenario.loader import load_scenario


def test_guidance_plugin_and_parameters_are_checked_before_the_run():
    with pytest.raises(ScenarioError, match=r'guidance\.pilot: MatchDescentGuidance: parameter k_h must be a number '
                                            r'in \[0.0, 1.0\], got 5'):
        check_guidance(load_scenario('study2_guided', ['guidance.pilot.parameters.k_h=5']))
    with pytest.raises(ScenarioError, match=r'guidance\.pilot: guidance plugin .* cannot be loaded'):
        check_guidance(load_scenario('study2_guided', ['guidance.pilot.plugin=no_such_module:Law']))


@pytest.mark.ros
def test_guidance_node_constructs_from_its_config(tmp_path):
    from node_testing import config_files, declared, endpoints, node_from_config

    from iac_guidance import guidance_node
    files = config_files(tmp_path)
    with node_from_config(guidance_node.make_participant, 'pilot', files['pilot']) as node:
        assert isinstance(node, guidance_node.GuidanceNode)
        assert declared(node) == {'config_file': str(files['pilot'])}
        assert endpoints(node) == (['/ac/state', '/cd/state', '/lv/state'], ['/ac/command'])
        assert type(node.law).__name__ == 'MatchDescentGuidance'
