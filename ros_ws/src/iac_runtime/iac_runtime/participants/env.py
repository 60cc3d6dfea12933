"""ROS-free logic of the environment participant: one batched, vectorized environment evaluation per step.

``EnvCore.serve(k, t_ns, points_by_requester)`` -> EnvSample message fields for the requesters in a fixed order
(the scenario's vehicles in file order, then the point requesters such as the cable). Gradients (with
``with_gradients``) are served for the single-point requesters only -- the vehicles, whose ``LinearizedEnvironment``
expands about their one point; a multi-point requester (the cable) uses the sampled values at each of its points and
no gradients (``iac_runtime.wire.env_gradient_points``: the message convention). They come from one
``Environment.sample_with_gradients`` call for all points with ``gradient_points`` = the vehicles' points, so the
gravity model is evaluated at the 6 perturbations of those points only (bench_core: ~210 us instead of ~280 us for
the 24 points of study 2; one call is cheaper than a gradient call for the vehicles plus a ``sample`` of the cable).
"""
from __future__ import annotations

import numpy as np

from iac_core.assembly import build_environment
from iac_core.constants import NS_PER_S
from iac_core.errors import IacError, RangeError

from .. import topics as T
from .. import wire as C
from ..ports import (ENV_REQUEST, ENV_SAMPLE, VEHICLE_STATE, InputKey, InputPort, InputRole, OutputPort, OutputRole,
                     Ports)
from .config import EnvConfig


def ports(cfg: EnvConfig) -> Ports:
    """Subscribes (all gated) /<vehicle>/state of every vehicle and /<requester>/env_request of the point
    requesters (the cable); publishes /env/sample (one batched EnvSample per step)."""
    ins = [InputPort(T.state_topic(v), VEHICLE_STATE, InputKey(InputRole.STATE, v)) for v in cfg.vehicles]
    ins += [InputPort(T.env_request_topic(r), ENV_REQUEST, InputKey(InputRole.ENV_REQUEST, r))
            for r in cfg.point_requesters]
    return Ports(tuple(ins), (OutputPort(T.ENV_SAMPLE, ENV_SAMPLE, OutputRole.ENV_SAMPLE),))


class EnvCore:
    def __init__(self, environment, requesters, with_gradients=True):
        self.env = environment
        self.requesters = list(requesters)
        self.with_gradients = bool(with_gradients)
        self._t_last_s = 0.0      # the last step's time: an ad-hoc query sees the environment of that step

    @classmethod
    def from_config(cls, cfg: EnvConfig) -> EnvCore:
        return cls(build_environment(cfg.environment), cfg.requesters, cfg.with_gradients)

    def _sample(self, p, with_gradients, gradient_points=None, t_s=0.0):
        env = self.env.at(t_s)            # the turbulence field at t_k (no-op without turbulence)
        if with_gradients:
            return env.sample_with_gradients(p, gradient_points=gradient_points)
        return env.sample(p), None

    def serve(self, k, t_ns, points_by_requester):
        missing = [r for r in self.requesters if r not in points_by_requester]
        if missing:
            raise RangeError(f'environment step {k}: no points from {missing}')
        pts = [np.asarray(points_by_requester[r], dtype=float).reshape(-1, 3) for r in self.requesters]
        counts = [p.shape[0] for p in pts]
        allp = np.concatenate(pts, axis=0) if pts else np.zeros((0, 3))
        if not np.all(np.isfinite(allp)):
            bad = [r for r, p in zip(self.requesters, pts) if not np.all(np.isfinite(p))]
            raise RangeError(f'environment step {k}: non-finite points from {bad}')
        gpts = C.env_gradient_points(counts)
        try:
            smp, grads = self._sample(allp, self.with_gradients, gpts, t_ns / NS_PER_S)
            self._t_last_s = t_ns / NS_PER_S
        except IacError as e:
            raise type(e)(f'environment step {k} (t = {t_ns / NS_PER_S:.6g} s): {e}') from None
        return C.env_sample_fields(k, t_ns, self.requesters, counts, allp, smp, grads, gradient_points=gpts)

    def query(self, points, with_gradients):
        """(ok, message, fields) for an ad-hoc GetEnvironment request."""
        p = np.asarray(points, dtype=float)
        if p.size % 3 or p.size == 0:
            return False, f'points_ecef must hold 3N > 0 values, got {p.size}', None
        p = p.reshape(-1, 3)
        if not np.all(np.isfinite(p)):
            return False, 'points_ecef must be finite', None
        try:
            smp, grads = self._sample(p, with_gradients, t_s=self._t_last_s)
        except IacError as e:
            return False, str(e), None
        return True, '', C.env_sample_fields(0, 0, ['query'], [p.shape[0]], p, smp, grads)
