"""DroneCAN (UAVCAN v0) for the few messages this stack uses: a fast, bit-exact codec.

``bits``: the v0 bit-level serialisation; ``messages``: the four message types;
``transport``: frames <-> transfers (CAN ID, tail byte, toggle, transfer CRC).
The ``dronecan`` package remains the reference: tests compare frames both ways.
"""
