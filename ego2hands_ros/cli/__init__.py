"""The ``ego2hands`` command: see :mod:`ego2hands_ros.cli.main`."""
