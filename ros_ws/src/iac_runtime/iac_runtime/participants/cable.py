"""ROS-free step logic of the cable participant.

Per lock-step k:
* ``tick(k, t_ns)`` -> EnvRequest fields: the cable's interpolation points for its state at t_k, with the ends
  extrapolated from step k-1 (``CableEnds.extrapolate(dt)``; k = 0: the assembly's exact initial ends). The
  environment is sampled there once per step and held over the step (the cable contract); the extrapolation
  error of the points (O(dt^3) jerk terms, sub-millimetre) is irrelevant for gravity and air data.
* ``step(k, t_ns, ac_msg, cd_msg, env_msg)`` -> (InterfaceForce fields, CableState fields): the ends at t_k from
  the AC and CD states stamped t_k; the outputs (tensions, deflections) at t_k on those ends (the model's state at
  t_k; the AC and CD accelerations are the vehicles' total ones, cable force included); then ``cable.step`` over
  [t_k, t_k+1] returns the end forces at t_k, their rates and the CD-end impedance about the CD path
  extrapolated from its state at t_k (r0, v0, a0 = the CD's position, velocity, acceleration at t_k). At the
  final step K only the outputs and the end forces at t_K (``cable.derivative``) are published.

The model is rebuilt from the participant's :class:`~iac_runtime.participants.config.CableConfig` with
``iac_core.assembly.restore_cable``: the assembled parameters, options and initial state (no second
initialization or equilibrium computation).
"""
from __future__ import annotations

import numpy as np

from iac_core.assembly import build_environment, cable_outputs, restore_cable
from iac_core.cable import AircraftEnd, CableEnds, CableStepResult, DeviceEnd
from iac_core.constants import NS_PER_S
from iac_core.monitors import attachment_velocity, cable_monitor

from .. import topics as T
from .. import wire as C
from ..ports import (CABLE_STATE, DIAGNOSTIC_ARRAY, ENV_REQUEST, ENV_SAMPLE, INTERFACE_FORCE, VEHICLE_STATE, InputKey,
                     InputPort, InputRole, OutputPort, OutputRole, Ports)
from .config import CableConfig

ENV_KEY = InputKey(InputRole.ENV)


def ports(cfg: CableConfig) -> Ports:
    """Subscribes (gated) /<ac>/state, /<cd>/state and /env/sample; publishes /<cable>/env_request (at the tick),
    /<cable>/force and /<cable>/state (one per step), /<cable>/status (on events: the validity monitors' warnings)."""
    ac, cd = cfg.link
    return Ports((InputPort(T.state_topic(ac), VEHICLE_STATE, InputKey(InputRole.STATE, ac)),
                  InputPort(T.state_topic(cd), VEHICLE_STATE, InputKey(InputRole.STATE, cd)),
                  InputPort(T.ENV_SAMPLE, ENV_SAMPLE, ENV_KEY)),
                 (OutputPort(T.env_request_topic(cfg.name), ENV_REQUEST, OutputRole.ENV_REQUEST),
                  OutputPort(T.cable_force_topic(cfg.name), INTERFACE_FORCE, OutputRole.FORCE),
                  OutputPort(T.cable_state_topic(cfg.name), CABLE_STATE, OutputRole.CABLE_STATE),
                  OutputPort(T.status_topic(cfg.name), DIAGNOSTIC_ARRAY, OutputRole.STATUS, per_step=False)))


def end_of_run_result(ef, outputs) -> CableStepResult:
    """The step result published at the final step K: the end forces at t_K, no rates, no impedance."""
    z3, z9 = np.zeros(3), np.zeros((3, 3))
    return CableStepResult(ef.force_on_aircraft_ecef_N, ef.moment_on_aircraft_ecef_Nm, ef.force_on_device_ecef_N,
                           z3, z3, z9, z9, outputs, substeps=0)


class CableCore:
    def __init__(self, cfg: CableConfig):
        self.config = cfg
        self.name = cfg.name
        self.ends0 = cfg.ends0.ends()
        env_full = build_environment(cfg.environment)
        self.cable = restore_cable(cfg.model, cfg.params, cfg.options, cfg.state0, self.ends0, env_full)
        # validity monitors and the running energy balance (iac_core.monitors), on the published outputs and forces
        self.monitor = cable_monitor(cfg.name, cfg.model, cfg.params, env_full)
        self.new_warnings = []
        self.model = str(cfg.model)
        self.ac_name, self.cd_name = cfg.link
        self.dt_s = cfg.dt_ns / NS_PER_S
        self.ends_prev = None

    @staticmethod
    def ends_from_msgs(ac_msg, cd_msg):
        a, d = C.StateView(ac_msg), C.StateView(cd_msg)
        return CableEnds(AircraftEnd(a.x[:3], a.x[3:], a.dcm_body_from_ecef, a.omega_body_radps, a.a_ecef_mps2),
                         DeviceEnd(d.x[:3], d.x[3:], d.a_ecef_mps2))

    def request_points(self, k):
        ends = self.ends0 if (k == 0 or self.ends_prev is None) else self.ends_prev.extrapolate(self.dt_s)
        return np.asarray(self.cable.interpolation_points_ecef(ends), dtype=float)

    def tick(self, k, t_ns):
        return C.env_request_fields(k, t_ns, self.name, self.request_points(k))

    def step(self, k, t_ns, ac_msg, cd_msg, env_msg, last=False):
        t_s = t_ns / NS_PER_S
        ends = self.ends_from_msgs(ac_msg, cd_msg)
        env, _ = C.env_from_msg(env_msg, self.name)
        cd = ends.device
        if last:
            self.cable.sync(t_s, ends)
            _, ef = self.cable.derivative(t_s, self.cable.get_state(), ends, env)
            out = cable_outputs(self.cable, ends, env)
            res, substeps = end_of_run_result(ef, out), 0
        else:
            # outputs at t_k: the model's state at t_k on the ends received for t_k (the ends its forces at t_k are
            # computed on, and those the monolithic reference records). Not the model's end-of-step-(k-1) outputs
            # (the frame and the CD on the ends extrapolated over step k-1): with the CD out of its predicted
            # path those differ by the end force's response to the CD's deviation (~30 N at t = 0.01 s when the
            # CD started out of balance; tests/iac_runtime/test_cable_outputs.py).
            self.cable.sync(t_s, ends)
            out = cable_outputs(self.cable, ends, env)
            res = self.cable.step(t_s, self.dt_s, ends, env)
            substeps = res.substeps
        self.ends_prev = ends
        ac = ends.aircraft
        v_att = attachment_velocity(ac.v_ecef_mps, ac.dcm_body_from_ecef, ac.omega_body_radps,
                                    self.config.params.attachment_offset_body_m)
        self.new_warnings.extend(self.monitor.check(k, t_s, out, res.force_on_aircraft_ecef_N,
                                                    res.force_on_device_ecef_N, v_att, cd.v_ecef_mps))
        force = C.interface_force_fields(k, t_ns, self.name, self.ac_name, self.cd_name, res, cd.r_ecef_m,
                                         cd.v_ecef_mps, cd.a_ecef_mps2)
        state = C.cable_state_fields(k, t_ns, self.name, self.model, out, substeps, self.monitor.potential_J)
        return force, state

    def take_warnings(self):
        w, self.new_warnings = self.new_warnings, []
        return w
