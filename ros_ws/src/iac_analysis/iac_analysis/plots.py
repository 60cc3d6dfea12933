"""Figures of a recorded run (matplotlib, Agg backend; data come from :mod:`.bagio` / :mod:`.metrics`).

Every function takes a :class:`~.bagio.BagData` (plus the excitation list of :func:`.metrics.excitations`),
writes one PNG into ``out_dir`` and returns its path, or None when the bag lacks the topics it needs.
Excitation times (the scenario's command schedule) are drawn as dashed vertical lines on every time plot.
"""
import math
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from iac_core.earth import LocalTangentPlane  # noqa: E402
from .metrics import DEFLECTIONS, energy_residual, lv_cd_distance  # noqa: E402

__all__ = ['plot_all', 'plot_cd_flight', 'plot_cable_deflections', 'plot_cable_tension', 'plot_formation',
           'plot_vehicles', 'plot_trajectory', 'plot_energy', 'plot_comparison', 'plot_sweep', 'reference_plane',
           'FIGURES']

DPI = 110
COLORS = {'lv': 'tab:red', 'ac': 'tab:blue', 'cd': 'tab:orange'}
FIGURES = {  # file name -> content (docs/results.md lists the same)
    'cd_flight.png': 'CD altitude, velocity, flight-path angle, azimuth vs time (paper Fig. 8, study 1)',
    'cable_deflections.png': 'CD-end cable deflections in the floating frame: xy, xz bending, lengthening, torsion',
    'cable_tension.png': 'cable tension at the AC attachment and at the CD end',
    'formation.png': 'altitudes and velocities of all vehicles and the LV-CD distance (paper Fig. 10, study 2;'
                     ' runs with an LV-CD distance)',
    'vehicles.png': 'every vehicle: altitude, ground speed, flight-path angle, azimuth',
    'trajectory.png': 'local tangent plane (ENU) top and side views of every vehicle (and cable snapshots)',
    'energy_residual.png': 'cable energy balance: work in, energy change, drag and damping dissipation, residual',
}


def _color(name, i):
    return COLORS.get(name, f'C{i % 10}')


def _mark(ax, exc):
    """Dashed vertical lines at the excitation times inside the plotted time range (the axis keeps its limits)."""
    lo, hi = ax.get_xlim()
    for t in sorted({e['t_s'] for e in exc}):
        if lo <= t <= hi:
            ax.axvline(t, color='0.4', ls='--', lw=0.9, zorder=0)
    ax.set_xlim(lo, hi)


def _legends(axes):
    for a in np.ravel(axes):
        if a.get_legend_handles_labels()[0]:
            a.legend(loc='best', fontsize=8)


def _exc_label(exc):
    if not exc:
        return ''
    parts = []
    for e in exc:
        f = ', '.join(f'{k}={v:g}' if isinstance(v, (int, float)) else f'{k}={v}' for k, v in e['fields'].items())
        parts.append(f"t={e['t_s']:g} s: {e['vehicle']} {f}")
    return 'excitations (dashed): ' + '; '.join(parts)


def _finish(fig, axes, exc, title, path):
    for ax in np.ravel(axes):
        _mark(ax, exc)
        ax.grid(True, alpha=0.3)
    fig.suptitle(title, fontsize=11)
    lab = _exc_label(exc)
    if lab:
        fig.text(0.5, 0.005, lab, ha='center', va='bottom', fontsize=7, color='0.3', wrap=True)
    fig.tight_layout(rect=(0, 0.03, 1, 0.96))
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _title(bag, what):
    name = bag.scenario.get('name') or bag.path.name
    model = (bag.scenario.get('cable') or {}).get('model')
    return f'{name}: {what}' + (f'  (cable model {model})' if model and bag.cable_names else '')


def plot_cd_flight(bag, exc, out_dir, vehicle='cd'):
    topic = f'/{vehicle}/state'
    if not bag.has(topic):
        return None
    s = bag[topic]
    t = s.t
    v_ned = s.vec('velocity_ned')
    fig, ax = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    ax[0, 0].plot(t, s['alt'], color=_color(vehicle, 0), label=f'{vehicle} altitude')
    ax[0, 0].set_ylabel('altitude h [m]')
    ax[0, 1].plot(t, np.linalg.norm(v_ned, axis=1), color=_color(vehicle, 0), label='ground speed |v|')
    if 'airspeed' in s.columns:
        ax[0, 1].plot(t, s['airspeed'], color='k', ls=':', lw=1, label='airspeed')
    ax[0, 1].set_ylabel('velocity [m/s]')
    ax[1, 0].plot(t, np.degrees(s['gamma']), color=_color(vehicle, 0), label='flight-path angle gamma')
    ax[1, 0].set_ylabel('gamma [deg]')
    ax[1, 1].plot(t, np.degrees(np.unwrap(np.asarray(s['chi'], float))), color=_color(vehicle, 0), label='azimuth chi')
    ax[1, 1].set_ylabel('chi [deg]')
    for a in ax[1]:
        a.set_xlabel('time t [s]')
    _legends(ax)
    return _finish(fig, ax, exc, _title(bag, f'{vehicle.upper()} flight state'), Path(out_dir) / 'cd_flight.png')


def plot_cable_deflections(bag, exc, out_dir):
    if not bag.cable_names:
        return None
    c = bag.cable_names[0]
    s = bag[f'/{c}/state']
    labels = {'tip_deflection_xy': ('bending in the x-y plane', 'deflection xy [m]', 1.0),
              'tip_deflection_xz': ('bending in the x-z plane', 'deflection xz [m]', 1.0),
              'tip_lengthening': ('lengthening along x_c', 'lengthening [m]', 1.0),
              'tip_torsion': ('torsion about x_c', 'torsion [deg]', 180.0 / math.pi)}
    fig, ax = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for a, k in zip(np.ravel(ax), DEFLECTIONS):
        lab, ylab, f = labels[k]
        if k in s.columns:
            a.plot(s.t, np.asarray(s[k], float) * f, color='tab:green', label=f'CD end: {lab}')
        a.set_ylabel(ylab)
    _legends(ax)
    for a in ax[1]:
        a.set_xlabel('time t [s]')
    return _finish(fig, ax, exc, _title(bag, 'CD-end cable deflections (floating frame)'),
                   Path(out_dir) / 'cable_deflections.png')


def plot_cable_tension(bag, exc, out_dir):
    if not bag.cable_names:
        return None
    s = bag[f'/{bag.cable_names[0]}/state']
    fig, ax = plt.subplots(1, 1, figsize=(10, 4))
    for k, lab, col in (('tension_aircraft', 'at the AC attachment', 'tab:blue'),
                        ('tension_device', 'at the CD end', 'tab:orange')):
        if k in s.columns:
            ax.plot(s.t, np.asarray(s[k], float) * 1e-3, color=col, label=f'tension {lab}')
    ax.set_xlabel('time t [s]')
    ax.set_ylabel('tension [kN]')
    ax.legend(loc='best', fontsize=8)
    return _finish(fig, ax, exc, _title(bag, 'cable tension'), Path(out_dir) / 'cable_tension.png')


def plot_formation(bag, exc, out_dir):
    names = bag.vehicle_names
    dist = lv_cd_distance(bag)
    if len(names) < 2 or dist is None:
        return None
    fig, ax = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
    for i, n in enumerate(names):
        s = bag[f'/{n}/state']
        ax[0].plot(s.t, np.asarray(s['alt']) * 1e-3, color=_color(n, i), label=n.upper())
        ax[1].plot(s.t, np.linalg.norm(s.vec('velocity_ned'), axis=1), color=_color(n, i), label=n.upper())
    ax[0].set_ylabel('altitude h [km]')
    ax[1].set_ylabel('ground speed |v| [m/s]')
    t, d, src = dist
    ax[2].plot(t, d, color='tab:purple', label='LV-CD distance')
    i = int(np.argmin(d))
    ax[2].plot([t[i]], [d[i]], 'v', color='tab:purple', label=f'min {d[i]:.1f} m at {t[i]:.2f} s')
    ax[2].set_title(f'source: {src}', fontsize=8)
    ax[2].set_ylabel('distance [m]')
    ax[2].set_xlabel('time t [s]')
    for a in ax:
        a.legend(loc='best', fontsize=8)
    return _finish(fig, ax, exc, _title(bag, 'formation: altitudes, velocities, LV-CD distance'),
                   Path(out_dir) / 'formation.png')


def plot_vehicles(bag, exc, out_dir):
    names = bag.vehicle_names
    if not names:
        return None
    fig, ax = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for i, n in enumerate(names):
        s = bag[f'/{n}/state']
        c = _color(n, i)
        ax[0, 0].plot(s.t, s['alt'], color=c, label=n.upper())
        ax[0, 1].plot(s.t, np.linalg.norm(s.vec('velocity_ned'), axis=1), color=c, label=n.upper())
        ax[1, 0].plot(s.t, np.degrees(s['gamma']), color=c, label=n.upper())
        ax[1, 1].plot(s.t, np.degrees(np.unwrap(np.asarray(s['chi'], float))), color=c, label=n.upper())
    for a, y in zip(np.ravel(ax), ('altitude h [m]', 'ground speed |v| [m/s]', 'flight-path angle gamma [deg]',
                                   'azimuth chi [deg]')):
        a.set_ylabel(y)
        a.legend(loc='best', fontsize=8)
    for a in ax[1]:
        a.set_xlabel('time t [s]')
    return _finish(fig, ax, exc, _title(bag, 'vehicle states'), Path(out_dir) / 'vehicles.png')


def reference_plane(bag):
    """The ENU plane of the figures (and of the 3D markers): at the first vehicle's first position."""
    names = bag.vehicle_names
    if not names:
        return None
    return LocalTangentPlane.at(bag[f'/{names[0]}/state'].vec('position_ecef')[0])


def plot_trajectory(bag, exc, out_dir, n_cable_snapshots=6):
    ltp = reference_plane(bag)
    if ltp is None:
        return None
    fig, ax = plt.subplots(2, 1, figsize=(10, 8))
    for i, n in enumerate(bag.vehicle_names):
        s = bag[f'/{n}/state']
        enu = ltp.position(s.vec('position_ecef'))
        c = _color(n, i)
        ax[0].plot(enu[:, 0] * 1e-3, enu[:, 1] * 1e-3, color=c, label=n.upper())
        ax[1].plot(enu[:, 0] * 1e-3, enu[:, 2] * 1e-3, color=c, label=n.upper())
        for a, j in ((ax[0], 1), (ax[1], 2)):
            a.plot(enu[0, 0] * 1e-3, enu[0, j] * 1e-3, 'o', color=c, ms=4)
            a.plot(enu[-1, 0] * 1e-3, enu[-1, j] * 1e-3, 's', color=c, ms=4)
        # excitation markers along the path
        for e in (e for e in exc if e['vehicle'] == n):
            k = int(np.searchsorted(s.t, e['t_s']))
            if 0 <= k < len(s):
                ax[1].plot(enu[k, 0] * 1e-3, enu[k, 2] * 1e-3, 'x', color='0.3', ms=6)
    if bag.cable_names:
        cs = bag[f'/{bag.cable_names[0]}/state']
        pts = cs.get('points_ecef')
        if isinstance(pts, np.ndarray) and pts.ndim == 2 and pts.shape[1] >= 6:
            for j, k in enumerate(np.linspace(0, len(cs) - 1, n_cable_snapshots).astype(int)):
                P = ltp.position(pts[k].reshape(-1, 3)) * 1e-3
                lab = 'cable snapshots' if j == 0 else None
                ax[0].plot(P[:, 0], P[:, 1], '-', color='0.2', lw=0.8, label=lab)
                ax[1].plot(P[:, 0], P[:, 2], '-', color='0.2', lw=0.8, label=lab)
    ax[0].set_xlabel('east [km]')
    ax[0].set_ylabel('north [km]')
    ax[0].set_title('top view (o start, s end; equal axes)', fontsize=9)
    ax[0].set_aspect('equal', adjustable='datalim')
    ax[1].set_xlabel('east [km]')
    ax[1].set_ylabel('up [km]')
    ax[1].set_title('side view (x: excitations)', fontsize=9)
    for a in ax:
        a.legend(loc='best', fontsize=8)
        a.grid(True, alpha=0.3)
    fig.suptitle(_title(bag, f'trajectory in the local tangent plane (ENU at lat {math.degrees(ltp.lat_rad):.4f} '
                             f'deg, lon {math.degrees(ltp.lon_rad):.4f} deg, h {ltp.alt_m:.0f} m)'), fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    path = Path(out_dir) / 'trajectory.png'
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def plot_energy(bag, exc, out_dir, er=None):
    er = er if er is not None else (energy_residual(bag, bag.cable_names[0]) if bag.cable_names else None)
    if er is None:
        return None
    fig, ax = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    ax[0].plot(er['t_s'], er['w_in_J'] * 1e-3, label='work done on the cable by the vehicles W_in')
    ax[0].plot(er['t_s'], er['delta_e_J'] * 1e-3, '--', label='cable energy change dE (kinetic+strain+potential)')
    if 'w_drag_J' in er:
        ax[0].plot(er['t_s'], er['w_drag_J'] * 1e-3, ':', label='drag dissipation W_drag')
        ax[0].plot(er['t_s'], er['w_damp_J'] * 1e-3, ':', label='damping dissipation W_damp')
    ax[0].set_ylabel('energy [kJ]')
    ax[1].plot(er['t_s'], er['residual_J'] * 1e-3, color='tab:red', label='residual W_in - dE - W_drag - W_damp')
    ax[1].set_ylabel('residual [kJ]')
    ax[1].set_xlabel('time t [s]')
    for a in ax:
        a.legend(loc='best', fontsize=8)
    return _finish(fig, ax, exc, _title(bag, 'cable coupling energy balance'), Path(out_dir) / 'energy_residual.png')


def plot_all(bag, exc, out_dir):
    """Every figure the bag's topics allow; returns {file name: path}."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    made = {}
    cds = [n for n in bag.vehicle_names if 'vehicle_type' in bag[f'/{n}/state'].columns
           and str(bag[f'/{n}/state']['vehicle_type'][0]) == 'cd'] or ['cd']
    for fn in (plot_vehicles, plot_trajectory, plot_formation, plot_cd_flight, plot_cable_deflections,
               plot_cable_tension, plot_energy):
        p = fn(bag, exc, out_dir, cds[0]) if fn is plot_cd_flight else fn(bag, exc, out_dir)
        if p is not None:
            made[Path(p).name] = str(p)
    return made


def plot_comparison(cmp, path, title='distributed vs monolithic reference'):
    """Differences over time from :func:`.compare.compare_bags`: position and velocity per vehicle (log
    scale) and the cable tension at both ends."""
    fig, ax = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
    for i, (n, d) in enumerate(cmp['vehicles'].items()):
        c = _color(n, i)
        ax[0].semilogy(d['t_s'], np.maximum(d['position_m'], 1e-12), color=c, label=n.upper())
        ax[1].semilogy(d['t_s'], np.maximum(d['velocity_mps'], 1e-12), color=c, label=n.upper())
    ax[0].set_ylabel('|r_dist - r_ref| [m]')
    ax[1].set_ylabel('|v_dist - v_ref| [m/s]')
    for c, d in cmp['cables'].items():
        for k, ls in (('tension_aircraft_N', '-'), ('tension_device_N', '--')):
            if k in d:
                ax[2].plot(d['t_s'], d[k], ls=ls, label=f'{c} {k[:-2].replace("_", " ")}')
    ax[2].set_ylabel('T_dist - T_ref [N]')
    ax[2].set_xlabel('time t [s]')
    for a in ax:
        a.grid(True, alpha=0.3, which='both')
        if a.get_legend_handles_labels()[0]:
            a.legend(loc='best', fontsize=8)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def plot_sweep(rows, path, title='coupling error over the macro step'):
    """rows: [{'macro_step_s', 'max_position_error_m', 'max_velocity_error_mps', 'max_tension_error_N'}]:
    log-log plot with first- and second-order reference slopes."""
    h = np.array([r['macro_step_s'] for r in rows], float)
    fig, ax = plt.subplots(1, 1, figsize=(7, 5))
    for k, lab, m in (('max_position_error_m', 'max position error [m]', 'o-'),
                      ('max_velocity_error_mps', 'max velocity error [m/s]', 's-'),
                      ('max_tension_error_N', 'max tension error [N]', '^-')):
        e = np.array([r.get(k) if r.get(k) is not None else np.nan for r in rows], float)
        if np.any(np.isfinite(e) & (e > 0)):
            ax.loglog(h * 1e3, e, m, label=lab)
    e0 = np.array([r.get('max_position_error_m') or np.nan for r in rows], float)
    ok = np.isfinite(e0) & (e0 > 0)
    if ok.sum() >= 2:
        i = int(np.argmax(np.where(ok, h, -np.inf)))
        hh = np.array([h[ok].min(), h[i]])
        for p, ls in ((1, ':'), (2, '--')):
            ax.loglog(hh * 1e3, e0[i] * (hh / h[i]) ** p, 'k' + ls, lw=0.8, label=f'order {p} slope')
    ax.set_xlabel('macro step [ms]')
    ax.set_ylabel('error (units in the legend)')
    ax.grid(True, which='both', alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc='best', fontsize=8)
    else:
        ax.text(0.5, 0.5, 'every error is zero', transform=ax.transAxes, ha='center')
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def plot_sweeps(sweeps, path, title='coupling error over the macro step'):
    """sweeps: {label: rows} (rows as in :func:`plot_sweep`, each with 'vehicles' -> name -> position_m -> max and
    'cables' -> name -> tension_*_N -> max): one panel per quantity (CD position, aircraft-end and device-end
    tension), one line per label, log-log with first- and second-order slopes."""
    panels = (('CD position: max |dr| [m]', lambda r: ((r.get('vehicles') or {}).get('cd') or {}).get('position_m', {})
               .get('max')),
              ('aircraft-end tension: max |dT| [N]', lambda r: _cable_stat(r, 'tension_aircraft_N')),
              ('device-end tension: max |dT| [N]', lambda r: _cable_stat(r, 'tension_device_N')))
    fig, axes = plt.subplots(1, len(panels), figsize=(15, 4.6))
    for ax, (lab, get) in zip(axes, panels):
        for name, rows in sweeps.items():
            h = np.array([r['macro_step_s'] for r in rows], float) * 1e3
            e = np.array([get(r) if get(r) is not None else np.nan for r in rows], float)
            ok = np.isfinite(e) & (e > 0)
            if ok.any():
                line, = ax.loglog(h[ok], e[ok], 'o-', label=name)
        hs = np.array(sorted({r['macro_step_s'] * 1e3 for rows in sweeps.values() for r in rows}))
        if hs.size >= 2:
            ylo, yhi = ax.get_ylim()
            y0 = np.sqrt(ylo * yhi)
            for p, ls in ((1, ':'), (2, '--')):
                ax.loglog(hs, y0 * (hs / hs[-1]) ** p, 'k' + ls, lw=0.8, label=f'order {p} slope')
        if hs.size:
            ax.set_xticks(hs, [f'{x:g}' for x in hs])
            ax.set_xticks([], minor=True)
        ax.set_xlabel('macro step [ms]')
        ax.set_title(lab, fontsize=10)
        ax.grid(True, which='both', alpha=0.3)
        ax.legend(loc='best', fontsize=7)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _cable_stat(row, key):
    for c in (row.get('cables') or {}).values():
        s = c.get(key)
        if s is not None:
            return s.get('max')
    return None
