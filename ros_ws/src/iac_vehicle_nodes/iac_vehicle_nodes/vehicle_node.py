"""Lock-step vehicle participant: a thin rclpy shell around :class:`iac_runtime.participants.vehicle.VehicleCore`.

Parameter: ``config_file`` (read-only), the participant's
:class:`~iac_runtime.participants.config.VehicleConfig` written by run_sim (``<out>/config/<vehicle>.json``):
the vehicle's specification, its assembled initial state and interface force, its cable role and guidance.

Subscribes and publishes what ``iac_runtime.participants.vehicle.ports`` declares: ``/env/sample`` (gated),
``/cable/force`` (gated; the aircraft and capturing device of the cable link), ``/<vehicle>/command`` (gated for a
lock-step guidance, latest-held for a free-running one; without a declared controller only listened to, to report a
publisher nobody declared); ``/<vehicle>/state`` (one per step), ``/<vehicle>/status``
(diagnostic_msgs/DiagnosticArray, on events: rejected, saturated or rate-limited commands, ignored commands of an
undeclared source, ground impact, and the validity monitors' warnings of ``iac_core.monitors``: each at its first
step, the run's list with count and worst value at the final tick; ``iac_core.monitors.status_entries``).
"""
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from iac_core.config import GuidanceMode
from iac_core.errors import ConfigError
from iac_runtime import wire as C
from iac_runtime.lockstep import Participant, participant_main, read_node_config
from iac_runtime.participants.config import VehicleConfig
from iac_core.monitors import FINAL, FIRST, status_entries
from iac_runtime.participants.vehicle import COMMAND_KEY, ENV_KEY, FORCE_KEY, UNDECLARED_KEY, VehicleCore, ports
from iac_runtime.ports import OutputRole


class VehicleNode(Participant):
    """A vehicle of type ``vehicle_type`` (None: any; the executables pin their type)."""

    vehicle_type = None

    def __init__(self, name='vehicle', **kw):
        super().__init__(name, **kw)
        self.config = read_node_config(self, VehicleConfig)
        vtype = self.config.vehicle.type
        if self.vehicle_type is not None and vtype != self.vehicle_type:
            raise ConfigError(f'{self.name}: vehicle {self.config.name!r} is of type {vtype}, this executable runs '
                              f'type {self.vehicle_type} (use {vtype}_node)')
        self.guidance_mode = self.config.guidance
        self.core = VehicleCore(self.config)
        p = ports(self.config)
        pubs = self.add_ports(p)
        self.state_pub = pubs[p.output(OutputRole.STATE)]
        self.status_pub = pubs[p.output(OutputRole.STATUS)]
        self._last_cmd_stamp = None
        self._impact_reported = False

    def on_tick(self, k, t_ns):
        self.state_pub.publish_fields(self.core.tick(k, t_ns))
        final = self.is_last_step(k) and self.core.monitor is not None
        self._publish_events(t_ns, k, final)

    def on_step(self, k, t_ns, inputs):
        cmd, source = None, ''
        msg = inputs.get(COMMAND_KEY)
        if msg is not None:
            stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.step)
            if self.guidance_mode == GuidanceMode.LOCKSTEP or stamp != self._last_cmd_stamp:
                cmd, source = C.command_from_msg(msg), msg.source or 'guidance'
                self._last_cmd_stamp = stamp
        foreign = inputs.get(UNDECLARED_KEY)
        if foreign is not None:
            self.core.note_undeclared(k, (foreign.header.stamp.sec, foreign.header.stamp.nanosec, foreign.step),
                                      foreign.source)
        self.core.step(k, t_ns, inputs[ENV_KEY], inputs.get(FORCE_KEY), cmd, source, last=self.is_last_step(k))
        if self.core.ground_impact is not None and not self._impact_reported:
            self._impact_reported = True
            kk, t = self.core.ground_impact
            text = f'{self.core.name}: ground impact at t = {t:.3f} s (step {kk})'
            self.core.events.append((kk, 'error', text))
            self.request_end(text)    # an event, not a failure: the run ends normally after step kk (issue 6)
        self._publish_events(t_ns)

    def _publish_events(self, t_ns, k_now=None, final=False):
        ev = self.core.take_events()
        entries = [{'level': lvl, 'name': self.core.name, 'message': text[:500], 'values': [('step', str(k))]}
                   for k, lvl, text in ev]
        if k_now is not None:
            entries += status_entries(k_now, self.core.take_warnings(), FIRST)
            if final:        # the run's warnings with their count and worst value, at the final tick
                entries += status_entries(k_now, self.core.monitor.warnings(), FINAL)
        if not entries:
            return
        arr = DiagnosticArray()
        C.fill(arr, {'header': C.header(t_ns, '')})
        levels = {'warn': DiagnosticStatus.WARN, 'error': DiagnosticStatus.ERROR}
        arr.status = [DiagnosticStatus(level=levels[e['level']], name=e['name'], message=e['message'],
                                       hardware_id=self.name,
                                       values=[KeyValue(key=a, value=b) for a, b in e['values']])
                      for e in entries]
        self.status_pub.publish(arr)


def make_participant(name=None, parameter_overrides=None, context=None, use_global_arguments=True, cls=VehicleNode):
    return cls(name or 'vehicle', context=context, parameter_overrides=parameter_overrides,
               use_global_arguments=use_global_arguments)


def main(argv=None):
    return participant_main(make_participant, argv)


def typed_executable(vehicle_type):
    """(node class, make_participant, main) of the executable that runs vehicles of one type only."""
    cls = type(f'{str(vehicle_type).capitalize()}Node', (VehicleNode,), {'vehicle_type': vehicle_type,
                                                                          '__module__': __name__})

    def make(name=None, parameter_overrides=None, context=None, use_global_arguments=True):
        return cls(name or str(vehicle_type), context=context, parameter_overrides=parameter_overrides,
                   use_global_arguments=use_global_arguments)

    return cls, make, lambda argv=None: participant_main(make, argv)


if __name__ == '__main__':
    raise SystemExit(main())
