"""The DDS transport profile of every process of a run: loopback only by default, multi-host only on request.

Fast DDS 2.14.5 (the middleware of these wheels and of a system ROS 2 Jazzy) reads the XML profile file named by
``FASTRTPS_DEFAULT_PROFILES_FILE`` when a process creates its DDS participant. :func:`apply` puts that variable
(and the discovery settings that go with it) into an environment; the run supervisor, the container, every
participant's ``main``, ``scripts/play_bag.py``, the bench and the tests call it, so no process of a run opens
a socket outside the profile.

**Loopback (default)**: ``dds_loopback.xml`` (shipped next to this module; also usable by a user's own ROS tools):
shared memory plus UDPv4 restricted to the interface 127.0.0.1, Fast DDS' builtin transports replaced, discovery
by unicast on 127.0.0.1 only (metatraffic locator and initial peers on 127.0.0.1, no multicast locator). Every
UDP socket of a run is bound to 127.0.0.1 (``tests/scripts/test_isolation.py``).

Why ``ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT`` and not ``LOCALHOST``: rmw_fastrtps (Jazzy) implements
LOCALHOST by *appending* its own shared-memory and an unrestricted UDPv4 transport to the participant's transports;
that transport's send sockets bind to 0.0.0.0 and to every external address even with a profile (measured here:
40 sockets of a study-2 run on 0.0.0.0 / the external address). SYSTEM_DEFAULT leaves the participant to the
profile, which confines discovery itself. Nodes started with plain LOCALHOST (RViz, a user's tool) still discover
the run's nodes and vice versa (both send to the well-known unicast ports on 127.0.0.1).

**Multi-host (opt-in)**: ``IAC_MULTI_HOST=1`` with ``IAC_MULTI_HOST_INTERFACES`` (this host's IPv4 addresses the
run may use, comma separated) and ``IAC_MULTI_HOST_PEERS`` (the other hosts' IPv4 addresses): the generated
profile allows 127.0.0.1 plus those interfaces, discovers by unicast to 127.0.0.1 and the peers (no multicast).
Tested between two network namespaces (``tests/scripts/test_multi_host.py``); docs/architecture.md,
"Isolation and multi-host".

Settings are validated once, where they enter (:func:`settings_from_env`, called by run_sim before anything
starts): an unknown ``IAC_MULTI_HOST`` value, a malformed address, an interface address that is not one of this
host's, a loopback or multicast peer raise :class:`iac_core.errors.ConfigError` naming the variable.
"""
import hashlib
import ipaddress
import os
import socket
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import MutableMapping, Optional, Tuple

from iac_core.errors import ConfigError

__all__ = ['LOOPBACK_PROFILE_FILE', 'NetworkSettings', 'settings_from_env', 'profile_xml', 'apply',
           'ENV_MULTI_HOST', 'ENV_INTERFACES', 'ENV_PEERS', 'PROFILE_ENV']

LOOPBACK_PROFILE_FILE = Path(__file__).resolve().with_name('dds_loopback.xml')
PROFILE_ENV = 'FASTRTPS_DEFAULT_PROFILES_FILE'   # the name Fast DDS 2.14 reads (FASTDDS_DEFAULT_PROFILES_FILE: 3.x)
ENV_MULTI_HOST = 'IAC_MULTI_HOST'
ENV_INTERFACES = 'IAC_MULTI_HOST_INTERFACES'
ENV_PEERS = 'IAC_MULTI_HOST_PEERS'
LOOPBACK = '127.0.0.1'
# Variables that would add transports, peers or a discovery server outside the profile: removed from a run's
# environment (FASTDDS_BUILTIN_TRANSPORTS is ignored anyway once builtin transports are off; removed for clarity).
OVERRIDDEN = ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS', 'ROS_DISCOVERY_SERVER', 'ROS_SUPER_CLIENT',
              'FASTDDS_BUILTIN_TRANSPORTS', 'FASTDDS_ENVIRONMENT_FILE')
# Unicast discovery reaches the participants 0..N-1 of a domain on each address (Fast DDS' maxInitialPeersRange);
# 32 is what rmw_fastrtps' own LOCALHOST mode uses; a study-2 run has 8 participants, the largest tested ~16.
MAX_INITIAL_PEERS_RANGE = 32


@dataclass(frozen=True)
class NetworkSettings:
    """Validated network settings of a run (see the module docstring)."""
    multi_host: bool = False
    interfaces: Tuple[str, ...] = ()   # this host's IPv4 addresses the run may use besides 127.0.0.1
    peers: Tuple[str, ...] = ()        # the other hosts' IPv4 addresses (unicast discovery)


def _addresses(environ, name):
    raw = environ.get(name, '')
    items = [s.strip() for s in raw.replace(';', ',').split(',') if s.strip()]
    out = []
    for s in items:
        try:
            a = ipaddress.IPv4Address(s)
        except ValueError:
            raise ConfigError(f'{name}: {s!r} is not an IPv4 address (expected a comma-separated list such as '
                              f'"10.0.0.2,10.0.0.3")') from None
        if str(a) not in out:
            out.append(str(a))
    return out


def _is_local_address(addr):
    """True if addr is assigned to an interface of this host (a socket can be bound to it)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind((addr, 0))
        return True
    except OSError:
        return False
    finally:
        s.close()


def settings_from_env(environ: Optional[MutableMapping] = None) -> NetworkSettings:
    """The run's network settings from ``IAC_MULTI_HOST`` (unset, 0 or 1) and, when it is 1,
    ``IAC_MULTI_HOST_INTERFACES`` and ``IAC_MULTI_HOST_PEERS`` (both required, IPv4 addresses)."""
    environ = os.environ if environ is None else environ
    flag = environ.get(ENV_MULTI_HOST, '').strip()
    if flag not in ('', '0', '1'):
        raise ConfigError(f'{ENV_MULTI_HOST}={flag!r}: expected 1 (multi-host opt-in) or 0 / unset (loopback only)')
    if flag != '1':
        return NetworkSettings()
    interfaces = _addresses(environ, ENV_INTERFACES)
    peers = _addresses(environ, ENV_PEERS)
    if not interfaces:
        raise ConfigError(f'{ENV_MULTI_HOST}=1 needs {ENV_INTERFACES}: the IPv4 address(es) of this host the run '
                          'may use (e.g. the address of the interface facing the other hosts)')
    if not peers:
        raise ConfigError(f'{ENV_MULTI_HOST}=1 needs {ENV_PEERS}: the IPv4 address(es) of the other hosts of the run')
    for a in interfaces:
        ip = ipaddress.IPv4Address(a)
        if ip.is_multicast or ip.is_unspecified or ip.is_loopback:
            raise ConfigError(f'{ENV_INTERFACES}: {a} is not a unicast address of a network interface '
                              f'({LOOPBACK} is always allowed; do not list it)')
        if not _is_local_address(a):
            raise ConfigError(f'{ENV_INTERFACES}: {a} is not an address of this host (no interface has it)')
    for a in peers:
        ip = ipaddress.IPv4Address(a)
        if ip.is_multicast or ip.is_unspecified or ip.is_loopback:
            raise ConfigError(f'{ENV_PEERS}: {a} is not the unicast address of another host')
    return NetworkSettings(True, tuple(interfaces), tuple(peers))


def _locator(addr, indent):
    return f'{indent}<locator><udpv4><address>{addr}</address></udpv4></locator>'


def profile_xml(settings: NetworkSettings = NetworkSettings()) -> str:
    """The Fast DDS XML profile of these settings (the loopback one is the shipped ``dds_loopback.xml``)."""
    allowed = [LOOPBACK] + list(settings.interfaces)
    peers = [LOOPBACK] + list(settings.peers)
    what = ('multi-host: 127.0.0.1 and ' + ', '.join(settings.interfaces) + '; unicast discovery to 127.0.0.1 and '
            + ', '.join(settings.peers)) if settings.multi_host else 'loopback only (127.0.0.1)'
    i6, i8, i10, i12 = ' ' * 6, ' ' * 8, ' ' * 10, ' ' * 12
    lines = [
        '<?xml version="1.0" encoding="UTF-8" ?>',
        '<!-- Fast DDS 2.14 profile of an in-air-capturing simulation run: ' + what + '.',
        '     Generated by iac_runtime.dds_profile (its docstring explains every choice); applied with',
        '     FASTRTPS_DEFAULT_PROFILES_FILE=<this file> and ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT. -->',
        '<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">',
        '  <profiles>',
        '    <transport_descriptors>',
        f'{i6}<transport_descriptor>',
        f'{i8}<transport_id>iac_shm</transport_id>',
        f'{i8}<type>SHM</type>',
        f'{i6}</transport_descriptor>',
        f'{i6}<transport_descriptor>',
        f'{i8}<transport_id>iac_udp</transport_id>',
        f'{i8}<type>UDPv4</type>',
        f'{i8}<maxInitialPeersRange>{MAX_INITIAL_PEERS_RANGE}</maxInitialPeersRange>',
        f'{i8}<interfaces>',
        f'{i10}<allowlist>',
        *[f'{i12}<interface name="{a}" netmask_filter="OFF"/>' for a in allowed],
        f'{i10}</allowlist>',
        f'{i8}</interfaces>',
        f'{i6}</transport_descriptor>',
        '    </transport_descriptors>',
        '    <participant profile_name="iac_run" is_default_profile="true">',
        '      <rtps>',
        f'{i8}<userTransports>',
        f'{i10}<transport_id>iac_shm</transport_id>',
        f'{i10}<transport_id>iac_udp</transport_id>',
        f'{i8}</userTransports>',
        f'{i8}<useBuiltinTransports>false</useBuiltinTransports>',
        f'{i8}<builtin>',
        f'{i10}<metatrafficUnicastLocatorList>',
        *[_locator(a, i12) for a in allowed],
        f'{i10}</metatrafficUnicastLocatorList>',
        f'{i10}<initialPeersList>',
        *[_locator(a, i12) for a in peers],
        f'{i10}</initialPeersList>',
        f'{i8}</builtin>',
        '      </rtps>',
        '    </participant>',
        '  </profiles>',
        '</dds>',
    ]
    return '\n'.join(lines) + '\n'


def _profile_file(settings, profile_dir, current=None):
    if not settings.multi_host:
        return LOOPBACK_PROFILE_FILE
    text = profile_xml(settings)
    if profile_dir is None and current:      # already applied (e.g. by run_sim): keep that file
        try:
            if Path(current).read_text() == text:
                return Path(current)
        except OSError:
            pass
    if profile_dir is not None:
        path = Path(profile_dir) / 'dds_multi_host.xml'
    else:   # content-addressed: concurrent processes with the same settings share one file
        digest = hashlib.sha256(text.encode()).hexdigest()[:16]
        path = Path(tempfile.gettempdir()) / f'iac_dds_multi_host_{digest}.xml'
    if not path.exists() or path.read_text() != text:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
        tmp.write_text(text)
        os.replace(tmp, path)
    return path


def apply(environ: Optional[MutableMapping] = None, settings: Optional[NetworkSettings] = None,
          profile_dir=None) -> NetworkSettings:
    """Put the run's DDS profile into ``environ`` (default: ``os.environ``, before rclpy is initialized):
    ``FASTRTPS_DEFAULT_PROFILES_FILE``, ``ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT``, and remove the variables
    that would add transports or peers outside it (``OVERRIDDEN``). ``settings``: default from ``environ``
    (:func:`settings_from_env`). ``profile_dir``: where a multi-host profile is written (a run's ``--out``);
    default a content-addressed file in the temp directory. Returns the settings applied."""
    environ = os.environ if environ is None else environ
    settings = settings_from_env(environ) if settings is None else settings
    for name in OVERRIDDEN:
        environ.pop(name, None)
    environ[PROFILE_ENV] = str(_profile_file(settings, profile_dir, environ.get(PROFILE_ENV)))
    environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SYSTEM_DEFAULT'
    return settings
