"""Opening a python-can bus: flags, then python-can's own configuration, then the SITL default.

The SITL default is python-can ``udp_multicast`` on the interface-local IPv6 group
``ff01::7575:7634`` (scope 1: looped back to local listeners, never put on a wire) on
python-can's default port 43113. Tests and tools listen on this group. On a vehicle, pass
``--can-interface socketcan --can-channel can0`` (or configure python-can).
"""

from __future__ import annotations

import ipaddress
import sys

import can

DEFAULT_INTERFACE = "udp_multicast"
DEFAULT_CHANNEL = "ff01::7575:7634"


class CanBusError(RuntimeError):
    pass


def _configured() -> dict[str, object] | None:
    try:
        cfg = can.util.load_config()
    except (can.CanInterfaceNotImplementedError, ValueError):
        return None
    return cfg if cfg.get("interface") else None


def bus_settings(interface: str | None, channel: str | None) -> tuple[str, str | None]:
    if interface is None:
        cfg = _configured()
        if cfg is not None:
            ch = cfg.get("channel")
            return str(cfg["interface"]), (None if channel is None and ch is None
                                           else str(channel or ch))
        interface = DEFAULT_INTERFACE
    if channel is None and interface == DEFAULT_INTERFACE:
        channel = DEFAULT_CHANNEL
    return interface, channel


def open_bus(interface: str | None = None, channel: str | None = None, fd: bool = False
             ) -> can.BusABC:
    """Open the bus; raise CanBusError with a one-line reason when it cannot be opened.

    The bus gets a ``uuv_description`` attribute, "interface:channel", for messages.
    """
    iface, chan = bus_settings(interface, channel)
    if iface == "udp_multicast" and chan is not None:
        _warn_if_leaves_host(chan)
    kwargs: dict[str, object] = {"interface": iface}
    if chan is not None:
        kwargs["channel"] = chan
    if iface in ("udp_multicast", "socketcan", "virtual"):
        kwargs["fd"] = True if iface == "udp_multicast" else fd
    try:
        bus = can.Bus(**kwargs)  # type: ignore[arg-type]
    except (can.CanError, OSError, ValueError, ImportError) as exc:
        raise CanBusError(f"cannot open CAN bus {iface}:{chan}: {exc}") from None
    bus.uuv_description = f"{iface}:{chan}"  # type: ignore[attr-defined]
    return bus


def _warn_if_leaves_host(group: str) -> None:
    try:
        addr = ipaddress.ip_address(group)
    except ValueError:
        return
    local = isinstance(addr, ipaddress.IPv6Address) and addr.is_multicast and (
        addr.packed[1] & 0x0F) == 1
    if not local:
        print(f"warning: CAN group {group} is not interface-local (ff01::/16); its traffic can "
              "leave this host", file=sys.stderr)
