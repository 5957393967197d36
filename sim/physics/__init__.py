"""The physical world: PyBullet, robots, control, localisation, the field and the radio.

Uses :mod:`rmipp.planning` (the GP fit of the communication maps) and nothing above it.
"""
