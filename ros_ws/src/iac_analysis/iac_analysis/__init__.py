"""Offline analysis of recorded runs (pure Python: rosbags + numpy; no ROS install needed).

* :mod:`.bagio`   -- read a rosbag2 bag (MCAP or SQLite3) with rosbags alone into per-topic numpy time series.
* :mod:`.metrics` -- key figures of a run: deflections, oscillation frequency / damping, LV-CD distance,
  the cable coupling's energy residual, final states (``summarize``).
* :mod:`.plots`   -- matplotlib figures (Agg backend), kept apart from the data code.

``scripts/analyze_bag.py`` is the command-line front end; docs/results.md lists the figures and the
``summary.json`` keys.
"""
from .bagio import BagData, BagError, TopicSeries, read_bag  # noqa: F401

__all__ = ['BagData', 'BagError', 'TopicSeries', 'read_bag']
