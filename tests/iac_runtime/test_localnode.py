"""batch mode's in-process node (iac_runtime.localnode): rclpy's parameter semantics without DDS.

Truth: rclpy's documented behaviour for the same declarations (static parameter typing: an override of another
type is refused, ``InvalidParameterTypeException``; a parameter declared by type only is unset,
``ParameterUninitializedException``), here as ConfigError naming the parameter. The end-to-end truth of batch mode
(bit-identical records to single and processes mode) is in tests/scripts/test_run_sim_nodes.py."""
import pytest
from rclpy.parameter import Parameter

from iac_core.errors import ConfigError
from iac_runtime.localnode import LocalContext, LocalNode, is_local
from iac_runtime.lockstep import Agent, parameters_from_dict


def node(**params):
    return LocalNode('n', LocalContext(), parameters_from_dict(params))


def test_overrides_are_read_with_their_declared_type():
    n = node(a=2.5, b=3, c='x', d=[1.0, 2.0])
    assert n.declare_parameter('a', 0.0).value == 2.5
    assert n.declare_parameter('b', 0).value == 3
    assert n.declare_parameter('c', '').value == 'x'
    assert n.declare_parameter('d', Parameter.Type.DOUBLE_ARRAY).value == [1.0, 2.0]
    assert n.declare_parameter('e', 7).value == 7          # no override: the default
    assert n.get_parameter('a').value == 2.5


def test_wrong_type_unset_and_undeclared_are_refused_with_the_name():
    n = node(a=3)
    with pytest.raises(ConfigError, match='parameter a = 3 has type INTEGER, expected DOUBLE'):
        n.declare_parameter('a', 0.0)
    n.declare_parameter('s', Parameter.Type.STRING_ARRAY)
    with pytest.raises(ConfigError, match='parameter s is not set'):
        n.get_parameter('s').value
    with pytest.raises(ConfigError, match='parameter z was not declared'):
        n.get_parameter('z')
    with pytest.raises(ConfigError, match='declared twice'):
        n.declare_parameter('s', 1)


def test_an_agent_on_a_local_context_has_no_dds_endpoints():
    """Agent.declare's range check and the endpoint stand-ins (no DDS: no publisher or subscriber counts)."""
    ctx = LocalContext()
    a = Agent('probe', context=ctx, parameter_overrides=parameters_from_dict({'x': 5.0}))
    assert is_local(a.context) and a.name == 'probe'
    with pytest.raises(ConfigError, match=r'parameter x = 5.0 outside \[0.0, 1.0\]'):
        a.declare('x', 0.5, lo=0.0, hi=1.0)
    from std_msgs.msg import String
    out = a._publisher(String, '/t', None)
    out.publish(String(data='nobody listens'))            # no local sink, no DDS: goes nowhere
    assert out.get_subscription_count() == 0
    a.destroy()


def test_a_service_is_declared_but_never_served():
    """Nothing outside a batch process can call a service: the runner serves none (no wait set at all)."""
    from std_srvs.srv import Trigger
    from iac_runtime.lockstep import Runner
    called = []
    a = Agent('svc', context=LocalContext())
    a.add_service(Trigger, '/x', called.append)
    r = Runner([a])
    assert r._srvs == [] and r._ws is None
    a.finish(0, 'done')
    r.run()
    assert called == []
    a.destroy()
