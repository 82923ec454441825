"""Test support of the driver (imported by tests, never by a node).

* :mod:`.sequences` -- the standard command sequence against a started driver, the same for
  every backend: :func:`~.sequences.run_standard_sequence`,
  :func:`~.sequences.check_standard_summary`, :class:`~.sequences.WireStatesProbe`.
"""
