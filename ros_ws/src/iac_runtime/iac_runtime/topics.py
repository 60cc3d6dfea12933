"""Topic names of a run (the single place that spells them; see docs/architecture.md). ROS-free; the QoS profiles
are in :mod:`iac_runtime.qos`.

Data topics carry exactly one message per lock-step and per topic, whose first field is a
``std_msgs/Header`` (or a ``builtin_interfaces/Time``) stamped with the step's sim time t_k: that stamp is
the key the participants gate on and the recorder writes as the bag time.
"""
# Lock-step control plane (clock master <-> participants)
CLOCK = '/clock'                   # rosgraph_msgs/Clock, one per step (for use_sim_time tools)
TICK = '/sim/tick'                 # iac_interfaces/StepTick, one per step
ACK = '/sim/ack'                   # iac_interfaces/StepAck, one per participant per step (shared topic)
REGISTER = '/sim/register'         # iac_interfaces/Register, start-up handshake
REGISTER_ACK = '/sim/register_ack'  # iac_interfaces/RegisterAck
STATUS = '/sim/status'             # iac_interfaces/RunStatus, transient local
SCENARIO = '/sim/scenario'         # std_msgs/String: the scenario YAML (written into the bag by the recorder)
VERSION = '/sim/version'           # std_msgs/String: software version (written into the bag by the recorder)

# Data plane
ENV_SAMPLE = '/env/sample'         # iac_interfaces/EnvSample, batched over every requester
ENV_SERVICE = '/env/get_environment'  # iac_interfaces/srv/GetEnvironment (ad-hoc, not lock-stepped)


def state_topic(vehicle):
    """/<vehicle>/state: iac_interfaces/VehicleState at t_k."""
    return f'/{vehicle}/state'


def status_topic(vehicle):
    """/<vehicle>/status: diagnostic_msgs/DiagnosticArray on events (rejected, saturated commands, ground impact)."""
    return f'/{vehicle}/status'


def sensor_topic(sensor):
    """/sensors/<sensor>: iac_interfaces/RelativeDistance (the distance sensors)."""
    return f'/sensors/{sensor}'


def command_topic(vehicle):
    """/<vehicle>/command: iac_interfaces/VehicleCommand for [t_k, t_k+1]."""
    return f'/{vehicle}/command'


def env_request_topic(requester):
    """/<requester>/env_request: iac_interfaces/EnvRequest (points beyond the vehicles' own positions)."""
    return f'/{requester}/env_request'


def cable_force_topic(cable='cable'):
    """/<cable>/force: iac_interfaces/InterfaceForce for [t_k, t_k+1]."""
    return f'/{cable}/force'


def cable_state_topic(cable='cable'):
    """/<cable>/state: iac_interfaces/CableState."""
    return f'/{cable}/state'
