"""The whole-workspace test run: its graph tests need the colcon install tree.

The graph-test harness (fixture ``ros_graph``) is the sma_common pytest plugin
:mod:`sma_common.testing.graph`, loaded through its ``pytest11`` entry point once
``install/setup.bash`` is sourced. This file only stops a run at once, saying so, when it is not.
"""

from __future__ import annotations

import pytest

#: The harness's plugin names: its entry point's, and its module's (``-p <module>``).
PLUGIN_NAMES = ('sma_ros_graph', 'sma_common.testing.graph')


def pytest_configure(config: pytest.Config) -> None:
    if not any(config.pluginmanager.has_plugin(name) for name in PLUGIN_NAMES):
        raise pytest.UsageError(
            'the graph-test harness (pytest plugin sma_ros_graph of sma_common) is not loaded: '
            'run `make setup` and `source install/setup.bash` (or pass -p sma_ros_graph when '
            'plugin autoloading is off)')
