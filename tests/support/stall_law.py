"""A user guidance law that flies the aircraft past stall (issue 10: a law drove the AC to 19.7 deg angle of attack
with no flag): it commands the AC's pitch to its 25 deg limit (rate-limited at 3 deg/s), so the AC's alpha =
theta - gamma climbs through its stall angle (~14.5 deg at study 2's Mach 0.47)."""
import math

from iac_guidance.law import GuidanceLaw


class PitchUpLaw(GuidanceLaw):
    PARAMETERS = {}

    def compute(self, t_s, states):
        return {'ac': {'theta_rad': math.radians(25.0)}}
