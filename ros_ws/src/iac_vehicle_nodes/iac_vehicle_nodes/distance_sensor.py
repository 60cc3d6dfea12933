"""Distance-sensor participant: the distance between two vehicles (the paper's LV-CD distance sensor) from their
states stamped t_k, published on ``/sensors/<sensor>`` (iac_interfaces/RelativeDistance) once per step.

Parameter: ``config_file``, the :class:`~iac_runtime.participants.config.SensorConfig` run_sim writes.
Subscribes: ``/<target>/state``, ``/<reference>/state`` (both gated). Publishes: ``/sensors/<sensor>``
(``iac_runtime.participants.sensor.ports``).
"""
from iac_runtime.lockstep import Participant, participant_main, read_node_config
from iac_runtime.participants.config import SensorConfig
from iac_runtime.participants.sensor import DistanceSensorCore, ports
from iac_runtime.ports import InputKey, InputRole, OutputRole


class DistanceSensorNode(Participant):
    def __init__(self, name='distance_sensor', **kw):
        super().__init__(name, **kw)
        self.config = read_node_config(self, SensorConfig)
        self.core = DistanceSensorCore.from_config(self.config)
        p = ports(self.config)
        self.pub = self.add_ports(p)[p.output(OutputRole.DISTANCE)]
        self._target = InputKey(InputRole.STATE, self.core.target)
        self._reference = InputKey(InputRole.STATE, self.core.reference)

    def on_step(self, k, t_ns, inputs):
        self.pub.publish_fields(self.core.measure(k, t_ns, inputs[self._target], inputs[self._reference]))


def make_participant(name=None, parameter_overrides=None, context=None, use_global_arguments=True):
    return DistanceSensorNode(name or 'distance_sensor', context=context, parameter_overrides=parameter_overrides,
                              use_global_arguments=use_global_arguments)


def main(argv=None):
    return participant_main(make_participant, argv)


if __name__ == '__main__':
    raise SystemExit(main())
