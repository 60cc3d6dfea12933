"""Lock-step environment participant: serves gravity and atmosphere for every vehicle and every requested point.

Parameter: ``config_file``, the :class:`~iac_runtime.participants.config.EnvConfig` run_sim writes (the
environment, the vehicles and point requesters it serves, ``with_gradients``: the vehicles need them for their
LinearizedEnvironment).
Subscribes (all gated): ``/<vehicle>/state`` of every vehicle, ``/<requester>/env_request`` (the cable).
Publishes: ``/env/sample`` (one batched EnvSample per step) (``iac_runtime.participants.env.ports``).
Service: ``/env/get_environment`` (GetEnvironment).
"""
from iac_interfaces.srv import GetEnvironment
from iac_runtime import topics as T
from iac_runtime import wire as C
from iac_runtime.lockstep import Participant, participant_main, read_node_config
from iac_runtime.participants.config import EnvConfig
from iac_runtime.participants.env import EnvCore, ports
from iac_runtime.ports import InputKey, InputRole, OutputRole


class EnvNode(Participant):
    def __init__(self, name='env', **kw):
        super().__init__(name, **kw)
        self.config = read_node_config(self, EnvConfig)
        self.vehicles = list(self.config.vehicles)
        self.point_requesters = list(self.config.point_requesters)
        self.core = EnvCore.from_config(self.config)
        p = ports(self.config)
        self.pub = self.add_ports(p)[p.output(OutputRole.ENV_SAMPLE)]
        self._state_keys = [(v, InputKey(InputRole.STATE, v)) for v in self.vehicles]
        self._request_keys = [(r, InputKey(InputRole.ENV_REQUEST, r)) for r in self.point_requesters]
        self.add_service(GetEnvironment, T.ENV_SERVICE, self._on_query)
        self._k = 0

    def on_step(self, k, t_ns, inputs):
        pts = {}
        for v, key in self._state_keys:
            p = inputs[key].position_ecef
            pts[v] = (p.x, p.y, p.z)
        for r, key in self._request_keys:
            pts[r] = inputs[key].points_ecef
        self.pub.publish_fields(self.core.serve(k, t_ns, pts))
        self._k = k

    def _on_query(self, request):
        resp = GetEnvironment.Response()
        ok, message, fields = self.core.query(request.points_ecef, request.with_gradients)
        resp.ok, resp.message = ok, message
        if ok:
            fields['step'] = self._k
            fields['header'] = C.header(self._k * (self.dt_ns or 0))
            C.fill(resp.sample, fields)
        return resp


def make_participant(name=None, parameter_overrides=None, context=None, use_global_arguments=True):
    return EnvNode(name or 'env', context=context, parameter_overrides=parameter_overrides,
                   use_global_arguments=use_global_arguments)


def main(argv=None):
    return participant_main(make_participant, argv)


if __name__ == '__main__':
    raise SystemExit(main())
