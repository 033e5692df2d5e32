"""The ``crowdtrack`` command line (``crowdtrack.cli.app:app``): one module per group of commands."""
