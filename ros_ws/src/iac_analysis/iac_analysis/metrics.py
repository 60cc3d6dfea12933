"""Key figures of a recorded run (pure numpy/scipy; no plotting, no ROS).

Signal analysis
---------------
* :func:`log_decrement` -- damped frequency and damping ratio from the successive extrema of ``x - offset``:
  the extrema's times give the damped period (mean spacing of successive extrema = T_d / 2), a straight-line fit
  of ``ln|x_i - offset|`` over their times gives the decay rate sigma (= -slope); then
  ``delta = sigma T_d`` (logarithmic decrement per period), ``zeta = delta / sqrt(4 pi^2 + delta^2)``,
  ``omega_n = omega_d / sqrt(1 - zeta^2)`` (e.g. Thomson & Dahleh, *Theory of Vibration with Applications*,
  5th ed., sec. 2.6).
* :func:`fit_damped_sinusoid` -- least-squares fit of the response of a damped linear oscillator,
  ``x(t) = c + d tau + exp(-sigma tau) (A cos(omega_d tau) + B sin(omega_d tau))``, ``tau = t - t_0``, by
  variable projection (the linear parameters c, d, A, B are solved exactly for each (sigma, omega_d); Golub &
  Pereyra 1973), started from the log-decrement / FFT estimate. ``omega_n = sqrt(sigma^2 + omega_d^2)``,
  ``zeta = sigma / omega_n``. The drift term d absorbs slow trends (a descending vehicle).
* :func:`oscillations_after` -- both estimates on the window after each excitation time.

Run figures (:func:`summarize`, the content of analyze_bag.py's summary.json; keys documented in
docs/results.md): max |CD-end deflections| and tensions, oscillation estimates after each excitation, the LV-CD
distance minimum and its time, the cable coupling's energy residual (:func:`energy_residual`), final states.
"""
import math
from dataclasses import asdict, dataclass

import numpy as np

from iac_core.constants import NS_PER_S, OMEGA_EARTH_RADPS
from iac_core.monitors import EnergyBalance, attachment_velocity, collect_warnings, energy_summary
from iac_core.monitors import cable_potential_J as _potential

__all__ = ['Oscillation', 'find_extrema', 'log_decrement', 'fit_damped_sinusoid', 'oscillations_after',
           'excitations', 'max_abs', 'min_distance', 'lv_cd_distance', 'energy_residual', 'run_warnings',
           'cable_potential_J', 'final_states', 'summarize', 'timeseries', 'DEFLECTIONS', 'OSCILLATION_SIGNALS']

# CableState fields of the CD-end deflections in the floating (cable) frame (paper Fig. 8) and their units
DEFLECTIONS = {'tip_deflection_xy': 'm', 'tip_deflection_xz': 'm', 'tip_lengthening': 'm', 'tip_torsion': 'rad'}
# signals whose oscillation after each excitation is estimated: (label, topic kind, field)
OSCILLATION_SIGNALS = (('cable.tip_deflection_xy', 'cable', 'tip_deflection_xy'),
                       ('cable.tip_deflection_xz', 'cable', 'tip_deflection_xz'),
                       ('cable.tip_lengthening', 'cable', 'tip_lengthening'),
                       ('cable.tension_device', 'cable', 'tension_device'),
                       ('cd.alt', 'cd', 'alt'))

_RUN_STATES = {0: 'WAITING', 1: 'RUNNING', 2: 'DONE', 3: 'FAILED', 4: 'STOPPED'}   # RunStatus constants
MIN_EXTREMA = 3               # at least three extrema (1.5 periods) for a frequency/damping estimate
NOISE_FLOOR_REL = 1e-9        # extrema below this fraction of the largest one are numerical noise, not peaks


@dataclass
class Oscillation:
    method: str                # 'fit' (damped-sinusoid least squares) or 'log_decrement'
    t_start_s: float
    t_end_s: float
    omega_d_radps: float = math.nan   # damped angular frequency
    omega_n_radps: float = math.nan   # undamped natural angular frequency
    zeta: float = math.nan            # damping ratio
    frequency_hz: float = math.nan    # damped frequency omega_d / (2 pi)
    period_s: float = math.nan
    amplitude: float = math.nan       # initial oscillation amplitude (signal units)
    offset: float = math.nan          # settled value c (fit) / offset used (log decrement)
    n_extrema: int = 0
    rms_residual: float = math.nan    # fit residual RMS (signal units)
    ok: bool = False
    note: str = ''

    def as_dict(self):
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in asdict(self).items()}


def _as_1d(name, a):
    a = np.asarray(a, dtype=float)
    if a.ndim != 1:
        raise ValueError(f'{name}: must be one-dimensional, got shape {a.shape}')
    return a


def find_extrema(t, y):
    """Times and values of the local extrema of y (sign change of the first difference), refined by a parabola
    through each extremum and its neighbours. Returns (t_ext, y_ext)."""
    t, y = _as_1d('t', t), _as_1d('y', y)
    if y.size < 3:
        return np.empty(0), np.empty(0)
    d = np.diff(y)
    s = np.sign(d)
    # carry the last non-zero slope sign over flat runs so a plateau counts once
    nz = s != 0
    if not nz.any():
        return np.empty(0), np.empty(0)
    idx = np.where(nz, np.arange(s.size), 0)
    np.maximum.accumulate(idx, out=idx)
    s = s[idx]
    s[:np.argmax(nz)] = s[np.argmax(nz)]
    i = np.nonzero(s[1:] != s[:-1])[0] + 1          # y[i] is an extremum
    i = i[(i > 0) & (i < y.size - 1)]
    if i.size == 0:
        return np.empty(0), np.empty(0)
    y0, y1, y2 = y[i - 1], y[i], y[i + 1]
    h0, h1 = t[i] - t[i - 1], t[i + 1] - t[i]
    # parabola through three (possibly unequally spaced) points: vertex time and value
    den = h0 * h1 * (h0 + h1)
    a = (h0 * (y2 - y1) - h1 * (y1 - y0)) / np.where(den == 0, 1, den)
    b = (h0 ** 2 * (y2 - y1) + h1 ** 2 * (y1 - y0)) / np.where(den == 0, 1, den)
    with np.errstate(divide='ignore', invalid='ignore'):
        dt = np.where(a != 0, -b / (2 * a), 0.0)
    dt = np.clip(dt, -h0, h1)
    return t[i] + dt, y1 + b * dt + a * dt ** 2


def _decay_offset(t, x):
    """The value a decaying oscillation settles to, from three successive extrema x0, x1, x2 of x: for
    x_i = c + A (-r)^i, c = (x0 x2 - x1^2) / (x0 + x2 - 2 x1) (median over the triples); the mean of the last
    quarter of the window when fewer than three extrema exist."""
    _, ye = find_extrema(t, x)
    if ye.size >= 3:
        x0, x1, x2 = ye[:-2], ye[1:-1], ye[2:]
        den = x0 + x2 - 2.0 * x1
        ok = np.abs(den) > 1e-12 * np.maximum(np.abs(x1), 1e-300)
        if ok.any():
            return float(np.median((x0 * x2 - x1 ** 2)[ok] / den[ok]))
    return float(np.mean(x[-max(2, x.size // 4):]))


def log_decrement(t, x, offset=None):
    """Damped frequency and damping ratio of ``x`` from its successive extrema (see the module docstring).

    ``offset``: the value x oscillates about (default: estimated from three successive extrema, see
    :func:`_decay_offset`).
    Returns an :class:`Oscillation` (``ok`` False with a note when fewer than MIN_EXTREMA extrema exist)."""
    t, x = _as_1d('t', t), _as_1d('x', x)
    out = Oscillation('log_decrement', float(t[0]) if t.size else math.nan, float(t[-1]) if t.size else math.nan)
    if t.size < 5:
        out.note = 'fewer than 5 samples'
        return out
    c = _decay_offset(t, x) if offset is None else float(offset)
    te, ye = find_extrema(t, x - c)
    keep = np.abs(ye) > NOISE_FLOOR_REL * max(np.max(np.abs(ye), initial=0.0), 1e-300)
    te, ye = te[keep], ye[keep]
    # alternating signs only (an extremum on the same side as the previous one is a ripple, not a half-period)
    if te.size:
        alt = np.concatenate([[True], np.sign(ye[1:]) != np.sign(ye[:-1])])
        te, ye = te[alt], ye[alt]
    out.n_extrema = int(te.size)
    if te.size < MIN_EXTREMA:
        out.note = f'only {te.size} extrema about the offset (need {MIN_EXTREMA})'
        return out
    half = float(np.mean(np.diff(te)))
    wd = math.pi / half
    slope, icpt = np.polyfit(te - te[0], np.log(np.abs(ye)), 1)
    sigma = -float(slope)
    wn = math.hypot(sigma, wd)
    out.omega_d_radps, out.omega_n_radps, out.zeta = wd, wn, sigma / wn
    out.frequency_hz, out.period_s = wd / (2 * math.pi), 2 * half
    out.amplitude = float(np.exp(icpt + sigma * (te[0] - t[0])))
    out.ok = bool(np.isfinite(out.zeta))
    return out


def _basis(tau, sigma, wd, drift):
    e = np.exp(-sigma * tau)
    cols = [np.ones_like(tau), e * np.cos(wd * tau), e * np.sin(wd * tau)]
    if drift:
        cols.insert(1, tau)
    return np.column_stack(cols)


def _projected(tau, x, sigma, wd, drift):
    M = _basis(tau, sigma, wd, drift)
    coef, *_ = np.linalg.lstsq(M, x, rcond=None)
    return x - M @ coef, coef


def _fft_omega(tau, x):
    """Dominant angular frequency of x (uniform or near-uniform samples) from a zero-padded FFT."""
    n = x.size
    dt = (tau[-1] - tau[0]) / (n - 1)
    y = (x - np.polyval(np.polyfit(tau, x, 1), tau)) * np.hanning(n)
    nfft = 1 << int(math.ceil(math.log2(n * 8)))
    spec = np.abs(np.fft.rfft(y, nfft))
    spec[0] = 0.0
    k = int(np.argmax(spec))
    return 2 * math.pi * k / (nfft * dt)


def fit_damped_sinusoid(t, x, drift=True, guess=None):
    """Least-squares damped-sinusoid fit of ``x(t)`` (see the module docstring). ``guess``: optional
    (sigma [1/s], omega_d [rad/s]); default from :func:`log_decrement`, else the FFT peak.
    Returns an :class:`Oscillation` (method 'fit')."""
    from scipy.optimize import least_squares

    t, x = _as_1d('t', t), _as_1d('x', x)
    out = Oscillation('fit', float(t[0]) if t.size else math.nan, float(t[-1]) if t.size else math.nan)
    if t.size < 8:
        out.note = 'fewer than 8 samples'
        return out
    tau = t - t[0]
    span = float(tau[-1])
    if not span > 0 or not np.all(np.isfinite(x)):
        out.note = 'empty time span or non-finite samples'
        return out
    scale = float(np.max(np.abs(x - np.mean(x))))
    if scale == 0.0:
        out.note = 'constant signal'
        return out
    xs = (x - np.mean(x)) / scale
    starts = []
    if guess is not None:
        starts.append((float(guess[0]), float(guess[1])))
    ld = log_decrement(t, x)
    if ld.ok:
        starts.append((ld.zeta * ld.omega_n_radps, ld.omega_d_radps))
    w_fft = _fft_omega(tau, x)
    if w_fft > 0:
        for s in (0.1, 1.0):
            starts.append((s * w_fft / (2 * math.pi) * 0.5, w_fft))
    if not starts:
        out.note = 'no frequency estimate'
        return out
    w_max = math.pi / (span / (t.size - 1))           # Nyquist
    best = None
    for s0, w0 in starts:
        w0 = min(max(w0, 2 * math.pi / (4 * span)), 0.99 * w_max)
        s0 = min(max(s0, -1.0 / span), 50.0 / span)
        try:
            r = least_squares(lambda p: _projected(tau, xs, p[0], p[1], drift)[0], x0=[s0, w0],
                              bounds=([-5.0 / span, 1e-6], [1e3 / span, w_max]), x_scale=[1.0 / span, w0],
                              xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=400)
        except ValueError:
            continue
        if best is None or r.cost < best.cost:
            best = r
    if best is None:
        out.note = 'least squares failed'
        return out
    sigma, wd = float(best.x[0]), float(best.x[1])
    res, coef = _projected(tau, xs, sigma, wd, drift)
    c = coef[0] * scale + float(np.mean(x))
    A, B = coef[-2] * scale, coef[-1] * scale
    wn = math.hypot(sigma, wd)
    out.omega_d_radps, out.omega_n_radps, out.zeta = wd, wn, sigma / wn
    out.frequency_hz, out.period_s = wd / (2 * math.pi), 2 * math.pi / wd
    out.amplitude, out.offset = float(math.hypot(A, B)), float(c)
    out.rms_residual = float(np.sqrt(np.mean(res ** 2)) * scale)
    out.n_extrema = ld.n_extrema
    cycles = wd * span / (2 * math.pi)
    out.ok = bool(best.success and 0.0 <= out.zeta < 1.0 and cycles >= 0.75
                  and out.rms_residual < 0.5 * out.amplitude)
    if not out.ok:
        out.note = (f'fit not an underdamped oscillation (zeta {out.zeta:.3g}, {cycles:.2g} cycles, '
                    f'rms {out.rms_residual:.3g} vs amplitude {out.amplitude:.3g})')
    return out


def oscillations_after(t, x, t_exc, t_end=None, settle_s=0.0):
    """Fit and log-decrement estimates on each window [t_e + settle_s, next excitation) (the last one to
    ``t_end`` or the end of the data). Returns a list of dicts {t_excitation_s, fit, log_decrement}."""
    t, x = _as_1d('t', t), _as_1d('x', x)
    t_end = float(t[-1]) if t_end is None else float(t_end)
    edges = sorted(float(e) for e in t_exc) + [t_end]
    out = []
    for j, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        last = j == len(edges) - 2
        m = (t >= a + settle_s) & ((t <= b) if last else (t < b)) & np.isfinite(x)
        if m.sum() < 8:
            fit = Oscillation('fit', a, b, note='fewer than 8 samples in the window')
            ld = Oscillation('log_decrement', a, b, note='fewer than 8 samples in the window')
        else:
            fit, ld = fit_damped_sinusoid(t[m], x[m]), log_decrement(t[m], x[m])
        out.append({'t_excitation_s': a, 'fit': fit.as_dict(), 'log_decrement': ld.as_dict()})
    return out


def excitations(scenario):
    """Command-schedule entries of a scenario mapping: sorted list of {t_s, vehicle, fields}."""
    out = []
    for name, v in ((scenario or {}).get('vehicles') or {}).items():
        for s in (v or {}).get('schedule') or []:
            if isinstance(s, dict) and 't_s' in s:
                out.append({'t_s': float(s['t_s']), 'vehicle': name,
                            'fields': {k: val for k, val in s.items() if k != 't_s'}})
    return sorted(out, key=lambda e: (e['t_s'], e['vehicle']))


def max_abs(t, x):
    """{max_abs, t_s, max, min} of a signal (None entries for an empty one)."""
    t, x = _as_1d('t', t), _as_1d('x', x)
    if x.size == 0:
        return {'max_abs': None, 't_s': None, 'max': None, 'min': None}
    i = int(np.nanargmax(np.abs(x)))
    return {'max_abs': float(abs(x[i])), 't_s': float(t[i]), 'max': float(np.nanmax(x)), 'min': float(np.nanmin(x))}


def min_distance(t, d):
    """{min_m, t_s, initial_m, final_m} of a distance series."""
    t, d = _as_1d('t', t), _as_1d('d', d)
    if d.size == 0:
        return None
    i = int(np.nanargmin(d))
    return {'min_m': float(d[i]), 't_s': float(t[i]), 'initial_m': float(d[0]), 'final_m': float(d[-1])}


def _common(ta, tb):
    """Indices of the common stamps of two sorted int64 stamp arrays."""
    _, ia, ib = np.intersect1d(ta, tb, assume_unique=False, return_indices=True)
    return ia, ib


def _sensor_distance(s):
    for k in ('distance', 'distance_m', 'range', 'data'):
        if k in s.columns and isinstance(s.columns[k], np.ndarray) and s.columns[k].ndim == 1:
            return np.asarray(s.columns[k], dtype=float)
    return None


def lv_cd_distance(bag, a='lv', b='cd'):
    """(t_s, d_m, source) of the LV-CD distance: the recorded distance sensor between a and b if any
    (``/sensors/<name>``, field ``distance``), else |r_a - r_b| from the two state topics; None if neither."""
    scen_sensors = (bag.scenario.get('sensors') or {})
    for topic in bag.sensor_topics:
        name = topic.split('/')[-1]
        between = (scen_sensors.get(name) or {}).get('between')
        if between is not None and set(between) != {a, b}:
            continue
        d = _sensor_distance(bag[topic])
        if d is not None and d.size:
            return bag[topic].t, d, topic
    sa, sb = f'/{a}/state', f'/{b}/state'
    if bag.has(sa) and bag.has(sb):
        A, B = bag[sa], bag[sb]
        ia, ib = _common(A.t_ns, B.t_ns)
        d = np.linalg.norm(A.vec('position_ecef')[ia] - B.vec('position_ecef')[ib], axis=1)
        return A.t[ia], d, f'|{sa}.position_ecef - {sb}.position_ecef|'
    return None


def cable_potential_J(points_ecef_m, mass_kg, omega_radps):
    """Gravitational + centrifugal potential energy [J] of the cable's mass per recorded step (points (K, 3N)):
    ``iac_core.monitors.cable_potential_J`` (the function the cable participant's online balance uses)."""
    return _potential(np.asarray(points_ecef_m, dtype=float).reshape(np.shape(points_ecef_m)[0], -1), mass_kg,
                      omega_radps)


def energy_residual(bag, cable='cable'):
    """Energy balance of the cable over the run (definition in docs/results.md), with the same arithmetic as the
    cable participant's online balance (``iac_core.monitors.EnergyBalance``):

    * work the vehicles do on the cable, ``W_in(t) = -int_0^t (F_ac . v_att + F_cd . v_cd) dt`` (trapezoid),
      with F_ac, F_cd the cable's forces on the vehicles (``/cable/force``), v_cd the CD's ground velocity and
      v_att the AC attachment point's velocity ``v_ac + C_be^T (omega_b x r_att_b)``;
    * the cable's energy change ``dE = d(T + V + U)``: kinetic T and strain V (incl. the joint spring) from
      ``/cable/state``, U the gravitational + centrifugal potential of its mass at the recorded points;
    * the dissipation the model reports, ``W_drag = int drag_dissipation dt``, ``W_damp = int damping_dissipation
      dt`` (``/cable/state``; bags without these fields: 0 and ``dissipation_included`` false);
    * ``residual(t) = W_in - dE - W_drag - W_damp``: the energy the partitioned coupling created (< 0: lost);
    * scale: the throughput ``S(t) = int (|P_in| + P_drag + P_damp) dt``; ``relative = |residual| / S``.
    Returns a dict with the time series (t_s, w_in_J, delta_e_J, w_drag_J, w_damp_J, throughput_J, residual_J,
    power_in_W) and its key figures (``summary``), or None when the bag lacks the topics.
    """
    fs, cs = f'/{cable}/force', f'/{cable}/state'
    if not (bag.has(fs) and bag.has(cs)):
        return None
    F, C = bag[fs], bag[cs]
    ac = str(F['aircraft'][0]) if 'aircraft' in F.columns else 'ac'
    cd = str(F['device'][0]) if 'device' in F.columns else 'cd'
    sa, sd = f'/{ac}/state', f'/{cd}/state'
    if not (bag.has(sa) and bag.has(sd)):
        return None
    A, D = bag[sa], bag[sd]
    t_ns = np.intersect1d(np.intersect1d(np.intersect1d(F.t_ns, C.t_ns), A.t_ns), D.t_ns)
    if t_ns.size < 2:
        return None
    iF = np.searchsorted(F.t_ns, t_ns)
    iC = np.searchsorted(C.t_ns, t_ns)
    iA = np.searchsorted(A.t_ns, t_ns)
    iD = np.searchsorted(D.t_ns, t_ns)
    t = t_ns / NS_PER_S            # as the participants' t_s = t_ns / NS_PER_S (the same rounding)
    f_ac = F.vec('force_on_aircraft')[iF]
    f_cd = F.vec('force_on_device')[iF]
    v_ac = A.vec('velocity_ecef')[iA]
    v_cd = D.vec('velocity_ecef')[iD]
    scen = bag.scenario
    cab = scen.get('cable') or {}
    off = np.asarray(cab.get('attachment_offset_body_m') or (0.0, 0.0, 0.0), dtype=float)
    if np.any(off != 0.0) and 'dcm_body_from_ecef' in A.columns:
        Cbe = np.asarray(A['dcm_body_from_ecef'], dtype=float)[iA].reshape(-1, 3, 3)
        w_b = A.vec('angular_rate_body')[iA]
        v_ac = np.stack([attachment_velocity(v_ac[i], Cbe[i], w_b[i], off) for i in range(t.size)])
    # per step as the online balance computes it (same operations, so the same bits)
    p_in = np.array([-(float(np.dot(f_ac[i], v_ac[i])) + float(np.dot(f_cd[i], v_cd[i]))) for i in range(t.size)])
    e_mech = np.asarray(C['kinetic_energy'], float)[iC] + np.asarray(C['strain_energy'], float)[iC]
    mass = float((cab.get('params') or {}).get('mass_kg', 500.0))
    rot = (scen.get('environment') or {}).get('earth_rotation', True)
    omega = OMEGA_EARTH_RADPS if rot else 0.0
    pts = C.get('points_ecef')
    pot_included = isinstance(pts, np.ndarray) and pts.ndim == 2 and pts.shape[1] >= 3
    # per step from the points, the call the online balance makes (the recorded potential_energy is that value; a
    # writer that leaves the field unset records 0, so the points are the source)
    u = (np.array([float(_potential(pts[i], mass, omega)) for i in iC]) if pot_included else np.zeros(t.size))
    diss = all(k in C.columns for k in ('drag_dissipation', 'damping_dissipation'))
    drag = np.asarray(C['drag_dissipation'], float)[iC] if diss else np.zeros(t.size)
    damp = np.asarray(C['damping_dissipation'], float)[iC] if diss else np.zeros(t.size)
    bal = EnergyBalance()
    for i in range(t.size):
        bal.add(float(t[i]), float(p_in[i]), float(e_mech[i] + u[i]), float(drag[i]), float(damp[i]))
    out = bal.series()
    out['power_in_W'] = p_in
    summ = energy_summary(out)
    summ.update({'potential_included': bool(pot_included), 'dissipation_included': bool(diss and bal.complete),
                 'cable_mass_kg': mass, 'aircraft': ac, 'device': cd})
    out['summary'] = summ
    return out


def run_warnings(bag_path):
    """The validity monitors' warnings of a run (``iac_core.monitors``), read from its bag's status topics
    (``/<vehicle>/status``, ``/<cable>/status``): a list of dicts (kind, source, first_step, first_t_s,
    first_value, worst, limit, unit, count, message), sorted by first step (``collect_warnings``)."""
    from rosbags.highlevel import AnyReader
    from .bagio import BagError, interface_typestore, resolve_bag_path
    bag = resolve_bag_path(bag_path)
    arrays = []
    try:
        reader = AnyReader([bag], default_typestore=interface_typestore())
        reader.open()
        try:
            conns = [c for c in reader.connections if c.topic.endswith('/status')
                     and c.msgtype == 'diagnostic_msgs/msg/DiagnosticArray']
            for conn, _, raw in reader.messages(connections=conns):
                arrays.append(reader.deserialize(raw, conn.msgtype))
        finally:
            reader.close()
    except Exception as e:  # noqa: BLE001  (rosbags/mcap raise many types on corrupt files)
        raise BagError(f'{bag}: cannot read the status topics ({type(e).__name__}: {e})') from None
    return collect_warnings(arrays)


def _f(x):
    x = float(x)
    return x if math.isfinite(x) else None


def final_states(bag):
    """Last recorded state of every vehicle (and the cable): SI values, angles also in degrees."""
    out = {}
    for name in bag.vehicle_names:
        s = bag[f'/{name}/state']
        i = -1
        v_ned = s.vec('velocity_ned')[i]
        d = {'t_s': float(s.t[i]), 'alt_m': _f(s['alt'][i]),
             'lat_deg': _f(math.degrees(s['lat_geodetic'][i])), 'lon_deg': _f(math.degrees(s['lon'][i])),
             'ground_speed_mps': _f(np.linalg.norm(v_ned)), 'velocity_ned_mps': [float(c) for c in v_ned],
             'position_ecef_m': [float(c) for c in s.vec('position_ecef')[i]],
             'velocity_ecef_mps': [float(c) for c in s.vec('velocity_ecef')[i]]}
        for k in ('airspeed', 'mach', 'dynamic_pressure', 'load_factor', 'mass'):
            if k in s.columns:
                d[k] = _f(s[k][i])
        for k in ('gamma', 'chi', 'alpha', 'beta', 'mu'):
            if k in s.columns:
                d[f'{k}_deg'] = _f(math.degrees(s[k][i]))
        out[name] = d
    for c in bag.cable_names:
        s = bag[f'/{c}/state']
        d = {'t_s': float(s.t[-1])}
        for k in ('tension_aircraft', 'tension_device', *DEFLECTIONS, 'strain_energy', 'kinetic_energy'):
            if k in s.columns:
                d[k] = _f(s[k][-1])
        out[c] = d
    return out


def _series(bag, kind, fld, cable):
    topic = f'/{cable}/state' if kind == 'cable' else f'/{kind}/state'
    if not bag.has(topic) or fld not in bag[topic].columns:
        return None
    s = bag[topic]
    return s.t, np.asarray(s[fld], dtype=float)


def summarize(bag, settle_s=0.0, energy=None):
    """The key figures of a run as a JSON-ready dict (keys documented in docs/results.md). ``energy``: a
    precomputed :func:`energy_residual` result (computed here when None)."""
    scen = bag.scenario
    exc = excitations(scen)
    out = {'bag': str(bag.path), 'storage': bag.storage, 'scenario': scen.get('name'), 'version': bag.version,
           'vehicles': bag.vehicle_names, 'cables': bag.cable_names,
           'topics': {k: int(v) for k, v in sorted(bag.message_counts.items())},
           'excitations': exc}
    if bag.has('/sim/status'):
        st = bag['/sim/status']
        code = int(st['state'][-1]) if 'state' in st.columns else -1
        out['run_status'] = {'state': _RUN_STATES.get(code, str(code)),
                             'message': str(st['message'][-1]) if 'message' in st.columns else '',
                             'step': int(st['step'][-1]) if 'step' in st.columns else None,
                             'sim_time_s': _f(st['sim_time'][-1]) if 'sim_time' in st.columns else None}
    cable = bag.cable_names[0] if bag.cable_names else None
    t_all = [bag[f'/{n}/state'].t for n in bag.vehicle_names]
    if t_all:
        out['t_start_s'] = float(min(x[0] for x in t_all))
        out['t_end_s'] = float(max(x[-1] for x in t_all))
        out['steps'] = int(max(x.size for x in t_all))
    if cable is not None:
        s = bag[f'/{cable}/state']
        out['cable_model'] = str(s['model'][0]) if 'model' in s.columns else (scen.get('cable') or {}).get('model')
        out['max_deflections'] = {k: dict(max_abs(s.t, s[k]), unit=u) for k, u in DEFLECTIONS.items()
                                  if k in s.columns}
        out['max_tension_N'] = {k: max_abs(s.t, s[k]) for k in ('tension_aircraft', 'tension_device')
                                if k in s.columns}
    osc = {}
    t_exc = [e['t_s'] for e in exc]
    t_exc_unique = sorted(set(t_exc))
    for label, kind, fld in OSCILLATION_SIGNALS:
        ser = _series(bag, kind, fld, cable) if (kind != 'cable' or cable) else None
        if ser is None or ser[0].size < 8:
            continue
        ts, xs = ser
        starts = [x for x in t_exc_unique if ts[0] <= x < ts[-1]] or [float(ts[0])]
        osc[label] = oscillations_after(ts, xs, starts, settle_s=settle_s)
    out['oscillations'] = osc
    dist = lv_cd_distance(bag)
    if dist is not None:
        out['lv_cd_distance'] = dict(min_distance(dist[0], dist[1]), source=dist[2])
    er = energy if energy is not None else (energy_residual(bag, cable) if cable else None)
    if er is not None:
        out['energy_residual'] = er['summary']
    out['final_states'] = final_states(bag)
    return out


# columns of timeseries.csv per vehicle: (csv suffix, VehicleState field, scale)
_VEHICLE_COLUMNS = (('alt_m', 'alt', 1.0), ('lat_deg', 'lat_geodetic', 180.0 / math.pi),
                    ('lon_deg', 'lon', 180.0 / math.pi), ('v_north_mps', 'velocity_ned.x', 1.0),
                    ('v_east_mps', 'velocity_ned.y', 1.0), ('v_down_mps', 'velocity_ned.z', 1.0),
                    ('gamma_deg', 'gamma', 180.0 / math.pi), ('chi_deg', 'chi', 180.0 / math.pi),
                    ('airspeed_mps', 'airspeed', 1.0), ('mach', 'mach', 1.0),
                    ('alpha_deg', 'alpha', 180.0 / math.pi), ('mu_deg', 'mu', 180.0 / math.pi),
                    ('load_factor', 'load_factor', 1.0),
                    ('x_ecef_m', 'position_ecef.x', 1.0), ('y_ecef_m', 'position_ecef.y', 1.0),
                    ('z_ecef_m', 'position_ecef.z', 1.0))
_CABLE_COLUMNS = (('tension_aircraft_N', 'tension_aircraft'), ('tension_device_N', 'tension_device'),
                  ('tip_deflection_xy_m', 'tip_deflection_xy'), ('tip_deflection_xz_m', 'tip_deflection_xz'),
                  ('tip_lengthening_m', 'tip_lengthening'), ('tip_torsion_rad', 'tip_torsion'),
                  ('strain_energy_J', 'strain_energy'), ('kinetic_energy_J', 'kinetic_energy'))


def timeseries(bag, energy=None):
    """(column names, (K, n) float array) of the run's main signals on the union of the recorded step times
    (NaN where a topic has no sample): t_s, per vehicle <name>_<quantity>, per cable <cable>_<quantity>,
    lv_cd_distance_m, the energy balance (cable_work_in_J, cable_energy_change_J, cable_drag_work_J,
    cable_damping_work_J, cable_energy_throughput_J, cable_energy_residual_J = work in - change - drag - damping)."""
    parts = []
    for n in bag.vehicle_names:
        s = bag[f'/{n}/state']
        cols = [(f'{n}_{suf}', np.asarray(s[f], float) * k) for suf, f, k in _VEHICLE_COLUMNS if f in s.columns]
        cols.insert(3, (f'{n}_ground_speed_mps', np.linalg.norm(s.vec('velocity_ned'), axis=1)))
        parts.append((s.t_ns, cols))
    for c in bag.cable_names:
        s = bag[f'/{c}/state']
        parts.append((s.t_ns, [(f'{c}_{suf}', np.asarray(s[f], float)) for suf, f in _CABLE_COLUMNS
                               if f in s.columns]))
    dist = lv_cd_distance(bag)
    if dist is not None:
        parts.append((np.round(dist[0] * 1e9).astype(np.int64), [('lv_cd_distance_m', dist[1])]))
    if energy is not None:
        parts.append((np.round(energy['t_s'] * 1e9).astype(np.int64),
                      [('cable_work_in_J', energy['w_in_J']), ('cable_energy_change_J', energy['delta_e_J']),
                       ('cable_drag_work_J', energy['w_drag_J']), ('cable_damping_work_J', energy['w_damp_J']),
                       ('cable_energy_throughput_J', energy['throughput_J']),
                       ('cable_energy_residual_J', energy['residual_J'])]))
    if not parts:
        return ['t_s'], np.zeros((0, 1))
    t_ns = np.unique(np.concatenate([p[0] for p in parts]))
    names, data = ['t_s'], [t_ns.astype(float) * 1e-9]
    for ts, cols in parts:
        idx = np.searchsorted(t_ns, ts)
        for name, v in cols:
            col = np.full(t_ns.size, np.nan)
            col[idx] = v
            names.append(name)
            data.append(col)
    return names, np.column_stack(data)
