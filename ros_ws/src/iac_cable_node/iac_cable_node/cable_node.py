"""Lock-step cable participant: a thin rclpy shell around :class:`iac_runtime.participants.cable.CableCore`.

Parameter: ``config_file``, the :class:`~iac_runtime.participants.config.CableConfig` run_sim writes (the model,
its resolved parameters and options, the link, the assembled initial state and ends).
Subscribes (gated): ``/<ac>/state``, ``/<cd>/state``, ``/env/sample``.
Publishes: ``/cable/env_request`` (at the tick), ``/cable/force`` and ``/cable/state`` (one per step)
(``iac_runtime.participants.cable.ports``), ``/cable/status`` (diagnostic_msgs/DiagnosticArray, on events: the
validity monitors' warnings of ``iac_core.monitors`` -- compression, bending, stress, below ground, energy residual
-- each at its first step, the run's list with count and worst value at the final step;
``iac_core.monitors.status_entries``).
"""
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from iac_runtime import wire as C
from iac_runtime.lockstep import Participant, participant_main, read_node_config
from iac_runtime.participants.cable import ENV_KEY, CableCore, ports
from iac_runtime.participants.config import CableConfig
from iac_core.monitors import FINAL, FIRST, status_entries
from iac_runtime.ports import InputKey, InputRole, OutputRole


class CableNode(Participant):
    def __init__(self, name='cable', **kw):
        super().__init__(name, **kw)
        self.config = read_node_config(self, CableConfig)
        self.core = CableCore(self.config)
        p = ports(self.config)
        pubs = self.add_ports(p)
        self.req_pub = pubs[p.output(OutputRole.ENV_REQUEST)]
        self.force_pub = pubs[p.output(OutputRole.FORCE)]
        self.state_pub = pubs[p.output(OutputRole.CABLE_STATE)]
        self.status_pub = pubs[p.output(OutputRole.STATUS)]
        self._ac = InputKey(InputRole.STATE, self.core.ac_name)
        self._cd = InputKey(InputRole.STATE, self.core.cd_name)

    def on_tick(self, k, t_ns):
        self.req_pub.publish_fields(self.core.tick(k, t_ns))

    def on_step(self, k, t_ns, inputs):
        last = self.is_last_step(k)
        force, state = self.core.step(k, t_ns, inputs[self._ac], inputs[self._cd], inputs[ENV_KEY], last=last)
        entries = status_entries(k, self.core.take_warnings(), FIRST)
        if last:
            entries += status_entries(k, self.core.monitor.warnings(), FINAL)
        if entries:     # before the step's gated outputs, so the recorder has it when it acks the step
            arr = DiagnosticArray()
            C.fill(arr, {'header': C.header(t_ns, '')})
            arr.status = [DiagnosticStatus(level=DiagnosticStatus.WARN, name=e['name'], message=e['message'],
                                           hardware_id=self.name,
                                           values=[KeyValue(key=a, value=b) for a, b in e['values']])
                          for e in entries]
            self.status_pub.publish(arr)
        self.force_pub.publish_fields(force)
        self.state_pub.publish_fields(state)


def make_participant(name=None, parameter_overrides=None, context=None, use_global_arguments=True):
    return CableNode(name or 'cable', context=context, parameter_overrides=parameter_overrides,
                     use_global_arguments=use_global_arguments)


def main(argv=None):
    return participant_main(make_participant, argv)


if __name__ == '__main__':
    raise SystemExit(main())
