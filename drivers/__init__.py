"""Hardware backends behind one interface (``drivers.interface.HardwareInterface``).

As python-can chooses a ``Bus`` backend by name, the rig chooses its hardware from the
scenario's ``[hardware] backend``. ``BACKENDS`` maps each name to ``module:Class``,
imported only when used, so a machine without a backend's libraries still runs the
others. ``can+mavlink`` is the robot on its buses: CiA 402 drives over CAN, an IMU over
MAVLink (the emulated robot of ``rig emulate``, or a real one).
"""

from __future__ import annotations

import importlib

BACKENDS = {
    "emulator": "drivers.sim.backend:EmulatorHardware",
    "emulator-threaded": "drivers.sim.backend:ThreadedEmulatorHardware",
    "can+mavlink": "drivers.bus_hardware:BusHardware",
}


def backend_class(name: str):
    """The class registered under ``name``; ValueError naming the known ones otherwise."""
    try:
        module, cls = BACKENDS[name].split(":")
    except KeyError:
        raise ValueError(f"hardware backend {name!r}: expected one of {', '.join(BACKENDS)}") from None
    return getattr(importlib.import_module(module), cls)
