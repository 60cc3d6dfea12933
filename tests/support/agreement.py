"""Test helper: the distributed cores (``lockstep_emulation.emulate``: the participants' step logic exchanging the
CDR bytes a ``single`` / ``processes`` run exchanges, byte for byte) and the monolithic reference
(``iac_core.assembly.reference_run``) of one scenario, as arrays on the macro-step grid.

``distributed_series`` / ``reference_series`` -> {'t_ns', 't_s', 'ac', 'cd' (positions, (K+1, 3) ECEF),
'tension_aircraft_N', 'tension_device_N'}.
"""
import numpy as np

from iac_analysis.typestore import make_typestore
from iac_core.assembly import reference_run
from iac_scenario.loader import load_scenario

from lockstep_emulation import emulate

_TS = None


def _typestore():
    global _TS
    _TS = _TS or make_typestore()
    return _TS


def distributed_series(scenario, overrides):
    raw = emulate(scenario, None, list(overrides))
    ts = _typestore()

    def dec(topic, typ):
        return [ts.deserialize_cdr(b, f'iac_interfaces/msg/{typ}') for b in raw[topic]]
    out = {}
    for v in ('ac', 'cd'):
        msgs = dec(f'/{v}/state', 'VehicleState')
        out[v] = np.array([[m.position_ecef.x, m.position_ecef.y, m.position_ecef.z] for m in msgs])
        out['t_ns'] = np.array([m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in msgs])
        out['t_s'] = out['t_ns'] * 1e-9
    cab = dec('/cable/state', 'CableState')
    out['tension_aircraft_N'] = np.array([m.tension_aircraft for m in cab])
    out['tension_device_N'] = np.array([m.tension_device for m in cab])
    return out


def reference_series(scenario, overrides, rtol=None):
    ref = reference_run(load_scenario(scenario, list(overrides)), rtol=rtol)
    return {'t_ns': np.asarray(ref.times_ns), 't_s': ref.times_ns * 1e-9,
            'ac': ref.states['ac'][:, :3], 'cd': ref.states['cd'][:, :3],
            'tension_aircraft_N': np.asarray(ref.cable_outputs['tension_aircraft_N'], float),
            'tension_device_N': np.asarray(ref.cable_outputs['tension_device_N'], float)}


def differences(a, b):
    """Max |dr| of the CD and the AC [m], max |dT| at both ends [N], the reference's (b's) max tension [N]."""
    n = min(a['t_s'].size, b['t_s'].size)
    if not np.array_equal(a['t_ns'][:n], b['t_ns'][:n]):
        raise AssertionError('the two runs are not on the same macro-step grid')
    err = {'cd_m': np.linalg.norm(a['cd'][:n] - b['cd'][:n], axis=1),
           'ac_m': np.linalg.norm(a['ac'][:n] - b['ac'][:n], axis=1),
           'tension_aircraft_N': np.abs(a['tension_aircraft_N'][:n] - b['tension_aircraft_N'][:n]),
           'tension_device_N': np.abs(a['tension_device_N'][:n] - b['tension_device_N'][:n])}
    out = {k: float(np.max(e)) for k, e in err.items()}
    out.update({f't_{k}_s': float(a['t_s'][int(np.argmax(e))]) for k, e in err.items()})
    out['reference_max_N'] = float(max(np.max(np.abs(b['tension_aircraft_N'])), np.max(np.abs(b['tension_device_N']))))
    return out
