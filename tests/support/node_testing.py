"""Test helper: construct a participant node from its configuration file in a private rclpy context (no clock
master, nothing runs), as run_sim's single mode does (``make_participant(name, parameter_overrides=...)``)."""
import contextlib

from iac_core.assembly import assemble
from iac_runtime.graph import participant_configs
from iac_runtime.participants.config import write_config
from iac_scenario.loader import load_scenario


def config_files(tmp_path, scenario='study2_guided', overrides=('cable.model=rigid',)):
    """{participant name: its configuration file} of a scenario (written as the supervisor writes them)."""
    cfgs = participant_configs(assemble(load_scenario(scenario, list(overrides))))
    return {c.name: write_config(c, tmp_path / 'config' / f'{c.name}.json') for c in cfgs}


@contextlib.contextmanager
def node_from_config(make_participant, name, path):
    import rclpy
    from rclpy.parameter import Parameter
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    agent = None
    try:
        agent = make_participant(name, parameter_overrides=[Parameter('config_file', value=str(path))], context=ctx,
                                 use_global_arguments=False)
        yield agent
    finally:
        if agent is not None:
            agent.destroy()
        rclpy.shutdown(context=ctx)


RCLPY_OWN = ('use_sim_time', 'start_type_description_service')    # declared by every rclpy Node


# declared by every lock-step agent (iac_runtime.lockstep.Agent): the run identity run_sim hands out
LOCKSTEP_OWN = ('run_id',)


def declared(agent):
    """The node's declared parameters (name -> value), without rclpy's own and the lock-step base class's."""
    return {n: p.value for n, p in agent.node._parameters.items() if n not in RCLPY_OWN + LOCKSTEP_OWN}


def endpoints(agent):
    """(input topics, output topics) of a participant, without the lock-step control topics."""
    control = {'/sim/tick', '/sim/ack', '/sim/register', '/sim/register_ack', '/sim/status'}
    ins = sorted({i.topic for i in agent._inputs} - control)
    outs = sorted(set(agent._outputs) - control)
    return ins, outs
