"""External guidance: write ``compute(t, states) -> commands`` and join a run (see docs/runtime-contract.md, "Nodes").

A guidance law is a subclass of :class:`GuidanceLaw` (pure Python, testable without ROS)::

    class HoldPitch(GuidanceLaw):
        def compute(self, t_s, states):             # states: {vehicle name: StateView} at t_s
            return {'ac': {'theta_rad': 0.05}}       # {vehicle: {iac_core command field: value}}

and is named in the scenario::

    guidance:
      pilot: {plugin: "my_pkg.my_module:HoldPitch", mode: lockstep, controls: [ac], parameters: {gain: 0.1}}

run_sim starts ``python -m iac_guidance.guidance_node`` (one parameter: its configuration file), which loads the
plugin (a plugin that hangs or fails is attributed to that node alone) and joins the run in the scenario's mode
(:func:`check_guidance` loads every plugin of a scenario without running it: the monolithic mode and the tests):

* ``lockstep`` (deterministic): a lock-step participant; at step k it receives every vehicle's state stamped t_k,
  calls ``compute(t_k, states)`` and publishes ``/<vehicle>/command`` stamped t_k for each controlled vehicle; the
  vehicles wait for it and fly it over [t_k, t_k+1]. Same scenario -> bit-identical run.
* ``free`` (free-running): not awaited by the clock master; it computes whenever a complete set of states of one
  step has arrived and publishes; the vehicles use the latest command received when they integrate (held until
  the next). Not deterministic (depends on timing), like a real external controller.

Fields a law returns are iac_core command fields (``alpha_rad, mu_rad, beta_rad`` for LV/CD; ``throttle, c_a,
psi_rad, theta_rad`` for the AC); fields it omits keep their previous value. Non-finite values are rejected by the
vehicle (the last valid command holds, reported on ``/<vehicle>/status``); values beyond the vehicle's limits are
saturated and flagged (``VehicleState.command_saturated``).
"""
from __future__ import annotations

import importlib
import math
from typing import Any, Mapping

import numpy as np

from iac_core.config import Scenario
from iac_core.errors import ConfigError, IacError, ScenarioError

__all__ = ['GuidanceLaw', 'MatchDescentGuidance', 'load_law', 'check_guidance']


class GuidanceLaw:
    """Base class of a guidance law. ``parameters``: the scenario's ``guidance.<name>.parameters`` mapping."""

    #: parameter name -> (default, lower, upper, description); validated by __init__
    PARAMETERS = {}

    def __init__(self, controls: tuple, parameters: Mapping[str, Any] | None = None,
                 vehicles: Mapping[str, str] | None = None):
        self.controls = tuple(controls)
        self.vehicles = dict(vehicles or {})        # name -> vehicle type
        self.params = {}
        given = dict(parameters or {})
        unknown = sorted(set(given) - set(self.PARAMETERS))
        if unknown:
            raise ConfigError(f'{type(self).__name__}: unknown parameters {unknown}; allowed {sorted(self.PARAMETERS)}')
        for k, (default, lo, hi, _desc) in self.PARAMETERS.items():
            v = given.get(k, default)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
                raise ConfigError(f'{type(self).__name__}: parameter {k} must be a number in [{lo}, {hi}], got {v!r}')
            self.params[k] = float(v)

    def compute(self, t_s: float, states: Mapping[str, Any]) -> dict[str, dict[str, float]]:
        """Commands for the step starting at t_s from the states at t_s -> {vehicle: {command field: value}}."""
        raise NotImplementedError


class MatchDescentGuidance(GuidanceLaw):
    """Example (study 2): the aircraft matches the launch vehicle's descent so the LV-CD distance closes.

    Measured: the LV and CD states (the CD hangs ~270 m behind and ~130 m below the AC). Relative position of the LV
    with respect to the CD in the CD's NED frame: along-track offset ``dx`` (positive: LV ahead of the CD, along the
    AC's ground track) and height difference ``dh = h_LV - h_CD``.

    * vertical: desired AC climb rate ``hdot_cmd = hdot_LV + k_h dh``, limited to [-hdot_max, hdot_climb_max]:
      while the LV is far above, the AC holds (nearly) level flight and the LV closes the height gap by its own
      sink rate; as the gap shrinks the AC matches the LV's sink rate (the CD settles just below the LV instead of
      the LV falling through its altitude). Pitch = trim pitch + asin(hdot_cmd / V) + k_gamma (gamma_cmd - gamma)
      (the semi-3-DOF AC flies its commanded attitude; a large pitch-up would swing the clamped cable and the CD
      down, hence the small climb limit);
    * along track: desired ground speed ``V_cmd = V_LV,horizontal + k_x dx``; throttle = trim + k_v (V_cmd - V),
      and below the trim throttle the spoilers open: ``c_a = 1 + k_ca (V - V_cmd)`` (speed brake).
    Gains are small-signal choices for the 747-like AC (phugoid period ~60-90 s): time constants of 5-20 s.
    """

    PARAMETERS = {
        'k_h': (0.05, 0.0, 1.0, 'height-gap gain [1/s]'),
        'hdot_max_mps': (60.0, 0.0, 200.0, 'sink-rate command limit [m/s]'),
        'hdot_climb_max_mps': (1.0, 0.0, 50.0, 'climb-rate command limit [m/s]'),
        'k_gamma': (1.0, 0.0, 10.0, 'flight-path-angle error gain on pitch [-]'),
        'k_x': (0.05, 0.0, 1.0, 'along-track gap gain [1/s]'),
        'dv_max_mps': (30.0, 0.0, 100.0, 'speed command offset limit [m/s]'),
        'k_v': (0.05, 0.0, 1.0, 'speed error gain on throttle [1/(m/s)]'),
        'k_ca': (0.05, 0.0, 1.0, 'speed error gain on the spoilers [1/(m/s)]'),
        'trim_theta_deg': (8.6024, -15.0, 25.0, 'trim pitch of the AC [deg]'),
        'trim_throttle': (0.5030, 0.0, 1.0, 'trim throttle of the AC [-]'),
    }

    def _names(self):
        lv = next((n for n, t in self.vehicles.items() if t == 'lv'), None)
        cd = next((n for n, t in self.vehicles.items() if t == 'cd'), None)
        ac = next((n for n in self.controls if self.vehicles.get(n) == 'ac'), None)
        if lv is None or cd is None or ac is None:
            raise ConfigError('MatchDescentGuidance needs an lv and a cd in the scenario and controls an ac, got '
                              f'vehicles {self.vehicles}, controls {self.controls}')
        return lv, cd, ac

    def compute(self, t_s, states):
        from iac_core.earth import dcm_ned_from_ecef
        p = self.params
        lv, cd, ac = self._names()
        s_lv, s_cd, s_ac = states[lv], states[cd], states[ac]
        c = dcm_ned_from_ecef(float(s_cd.msg.lat_geodetic), float(s_cd.msg.lon))
        v_ac_ned = c @ s_ac.x[3:]
        v_lv_ned = c @ s_lv.x[3:]
        track = v_ac_ned[:2] / max(np.hypot(*v_ac_ned[:2]), 1e-6)
        d_ned = c @ (s_lv.x[:3] - s_cd.x[:3])
        dx = float(d_ned[:2] @ track)
        dh = float(s_lv.alt_m - s_cd.alt_m)
        hdot_lv = float(-v_lv_ned[2])
        hdot_cmd = float(np.clip(hdot_lv + p['k_h'] * dh, -p['hdot_max_mps'], p['hdot_climb_max_mps']))
        v_ac = float(np.linalg.norm(v_ac_ned))
        gamma = math.asin(max(-1.0, min(1.0, -v_ac_ned[2] / max(v_ac, 1e-6))))
        gamma_cmd = math.asin(max(-1.0, min(1.0, hdot_cmd / max(v_ac, 1e-6))))
        theta = math.radians(p['trim_theta_deg']) + gamma_cmd + p['k_gamma'] * (gamma_cmd - gamma)
        v_h_ac = float(v_ac_ned[:2] @ track)
        v_cmd = float(v_lv_ned[:2] @ track) + float(np.clip(p['k_x'] * dx, -p['dv_max_mps'], p['dv_max_mps']))
        ev = v_cmd - v_h_ac
        throttle = float(np.clip(p['trim_throttle'] + p['k_v'] * ev, 0.0, 1.0))
        c_a = float(np.clip(1.0 - p['k_ca'] * ev, 1.0, 2.0))
        return {ac: {'theta_rad': theta, 'throttle': throttle, 'c_a': c_a}}


def load_law(plugin: str, controls: tuple, parameters: Mapping[str, Any],
             vehicles: Mapping[str, str]) -> GuidanceLaw:
    """Instantiate 'package.module:Class' (a GuidanceLaw subclass)."""
    mod_name, _, cls_name = str(plugin).partition(':')
    try:
        cls = getattr(importlib.import_module(mod_name), cls_name)
    except (ImportError, AttributeError) as e:
        raise ConfigError(f'guidance plugin {plugin!r} cannot be loaded: {e}') from None
    if not (isinstance(cls, type) and issubclass(cls, GuidanceLaw)):
        raise ConfigError(f'guidance plugin {plugin!r} is not a GuidanceLaw subclass')
    return cls(controls, parameters, vehicles)


def check_guidance(scenario: Scenario) -> None:
    """Load every guidance plugin of the scenario with its parameters: a broken plugin or a bad parameter is a
    ScenarioError naming the guidance's key path."""
    vehicles = {v.name: str(v.type) for v in scenario.vehicles}
    for g in scenario.guidance:
        if g.external:
            continue                 # a node the user starts: nothing to load here
        try:
            load_law(g.plugin, g.controls, dict(g.parameters), vehicles)
        except IacError as e:
            raise ScenarioError(f'{scenario.source}: guidance.{g.name}: {e}') from None
