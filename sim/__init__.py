"""Everything that runs, split by role.

- :mod:`rmipp.sim.physics`: PyBullet world, robots, control, localisation, field, radio;
- :mod:`rmipp.sim.mission`: scenario schema, Algorithm 1, meetings, recording, results;
- :mod:`rmipp.sim.experiments`: Monte Carlo runner, tables, figures;
- :mod:`rmipp.sim.commands`: the ``rmipp`` command line.

Imports run one way: commands -> experiments -> mission -> physics -> planning -> resilience.
"""
