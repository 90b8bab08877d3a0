"""The real4leg firmware, emulated: a development tool, not a robot backend.

`modelac emulate` (pipeline/emulate.py) serves robots/real4leg/PROTOCOL.md on a pty or a TCP
socket with a pybullet robot behind it, so the serial driver (backends/real4leg.py) is tested end
to end without hardware. The driver cannot tell the difference; no backend imports this package.

    firmware.py  the microcontroller: frames in, replies out, physics through a PybulletWorld
    lines.py     the pty pair and the TCP listener the bytes travel on
    record.py    the JSON-lines record of what crossed the wire (what the tests assert on)
    serve.py     the real-time loop that ties them together
"""
