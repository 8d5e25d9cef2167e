"""Command-line interface (``warpwater``, ``python -m warpwater``)."""
