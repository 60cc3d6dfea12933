"""Difference between two runs of one scenario (the monolithic reference and a distributed run), and the
observed order of the coupling error over a macro-step sweep. Pure numpy; used by scripts/compare_reference.py.

Per vehicle, on the stamps both bags hold: ``dr(t) = |r_dist - r_ref|``, ``dv(t) = |v_dist - v_ref|`` (ECEF,
ground velocity); per cable ``dT(t) = T_dist - T_ref`` for the tension at both ends. Key figures: max, final and
RMS over time.

Observed order: for errors e_i at macro steps h_i, consecutive orders ``p_i = ln(e_{i+1}/e_i) / ln(h_{i+1}/h_i)``
and the least-squares slope of ``ln e`` over ``ln h`` (the usual grid-refinement estimate, e.g. Roache,
*Verification and Validation in Computational Science and Engineering*, 1998, ch. 5).
"""
import math

import numpy as np

from iac_core.errors import ConfigError

__all__ = ['compare_bags', 'observed_order', 'ERROR_KEYS']

ERROR_KEYS = ('position_m', 'velocity_mps')


def _stats(t, e):
    e = np.asarray(e, dtype=float)
    if e.size == 0:
        return {'max': None, 't_max_s': None, 'final': None, 'rms': None}
    i = int(np.argmax(np.abs(e)))
    return {'max': float(abs(e[i])), 't_max_s': float(t[i]), 'final': float(e[-1]),
            'rms': float(np.sqrt(np.mean(e ** 2)))}


def compare_bags(ref, dist):
    """Compare two :class:`~.bagio.BagData` of the same scenario. Returns a dict with, per vehicle and per cable,
    the time series (``t_s``, ``position_m``, ``velocity_mps`` / ``tension_aircraft_N``, ``tension_device_N``) and
    their statistics (``stats``). Raises ConfigError when the bags share no vehicle or no stamp."""
    common = [n for n in ref.vehicle_names if n in dist.vehicle_names]
    if not common:
        raise ConfigError(f'compare: the bags share no vehicle (reference {ref.vehicle_names}, '
                          f'distributed {dist.vehicle_names})')
    out = {'vehicles': {}, 'cables': {}}
    for n in common:
        a, b = ref[f'/{n}/state'], dist[f'/{n}/state']
        t_ns, ia, ib = np.intersect1d(a.t_ns, b.t_ns, return_indices=True)
        if t_ns.size == 0:
            raise ConfigError(f'compare: /{n}/state: no common stamps (reference {a.t[0]:g}..{a.t[-1]:g} s, '
                              f'distributed {b.t[0]:g}..{b.t[-1]:g} s)')
        t = t_ns * 1e-9
        dr = np.linalg.norm(b.vec('position_ecef')[ib] - a.vec('position_ecef')[ia], axis=1)
        dv = np.linalg.norm(b.vec('velocity_ecef')[ib] - a.vec('velocity_ecef')[ia], axis=1)
        dh = np.asarray(b['alt'], float)[ib] - np.asarray(a['alt'], float)[ia]
        out['vehicles'][n] = {'t_s': t, 'position_m': dr, 'velocity_mps': dv, 'altitude_m': dh,
                              'stats': {'position_m': _stats(t, dr), 'velocity_mps': _stats(t, dv),
                                        'altitude_m': _stats(t, dh)}}
    for c in ref.cable_names:
        if c not in dist.cable_names:
            continue
        a, b = ref[f'/{c}/state'], dist[f'/{c}/state']
        t_ns, ia, ib = np.intersect1d(a.t_ns, b.t_ns, return_indices=True)
        t = t_ns * 1e-9
        d = {'t_s': t, 'stats': {}}
        for k in ('tension_aircraft', 'tension_device'):
            if k in a.columns and k in b.columns:
                e = np.asarray(b[k], float)[ib] - np.asarray(a[k], float)[ia]
                ref_scale = float(np.max(np.abs(np.asarray(a[k], float)[ia]))) if ia.size else 0.0
                d[f'{k}_N'] = e
                d['stats'][f'{k}_N'] = dict(_stats(t, e), reference_max_N=ref_scale)
        out['cables'][c] = d
    out['summary'] = {
        'max_position_error_m': max(v['stats']['position_m']['max'] for v in out['vehicles'].values()),
        'max_velocity_error_mps': max(v['stats']['velocity_mps']['max'] for v in out['vehicles'].values()),
        'max_tension_error_N': max([s['max'] for c in out['cables'].values() for s in c['stats'].values()
                                    if s['max'] is not None], default=None),
        'common_steps': int(min(v['t_s'].size for v in out['vehicles'].values())),
    }
    return out


def observed_order(h, e):
    """Observed convergence order of errors e over step sizes h (both > 0): dict with the consecutive orders
    and the least-squares slope of ln e over ln h (None where an error is zero or not finite)."""
    h = np.asarray(h, dtype=float)
    e = np.asarray(e, dtype=float)
    if h.shape != e.shape or h.size < 2:
        raise ConfigError(f'observed_order: need >= 2 matching (h, e) pairs, got {h.size} and {e.size}')
    if np.any(~(h > 0)):
        raise ConfigError(f'observed_order: step sizes must be > 0, got {h.tolist()}')
    order = np.argsort(h)
    h, e = h[order], e[order]
    ok = np.isfinite(e) & (e > 0)
    pair = []
    for i in range(h.size - 1):
        if ok[i] and ok[i + 1] and h[i + 1] != h[i]:
            pair.append(float(math.log(e[i + 1] / e[i]) / math.log(h[i + 1] / h[i])))
        else:
            pair.append(None)
    slope = float(np.polyfit(np.log(h[ok]), np.log(e[ok]), 1)[0]) if ok.sum() >= 2 else None
    return {'h': h.tolist(), 'e': [float(x) for x in e], 'pairwise': pair, 'fit': slope}
