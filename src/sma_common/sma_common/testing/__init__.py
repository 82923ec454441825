"""Test support for the workspace's packages (loaded by pytest, never by a node).

* :mod:`.graph` -- the graph-test harness, a pytest plugin (entry point ``sma_ros_graph``):
  fixture ``ros_graph``, :class:`~.graph.RosGraph`, :class:`~.graph.NodeProcess`.
"""
