"""The ``sb3-skip`` command line (see :mod:`sb3_skip.cli.main`)."""
