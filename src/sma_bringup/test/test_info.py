"""``info``: what ros2 bag info prints, on our bags and on rosbag2's, as text and JSON."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from sma_bag.info import describe, format_text
from sma_bag.reader import BagReader
from sma_bag.testing import T0, write_bag

RESOURCES = Path(__file__).resolve().parents[3] / 'test' / 'resources' / 'rosbag2'


def test_describe_counts_rates_and_services(tmp_path):
    bag = write_bag(tmp_path / 'b', n=11, period_ns=100_000_000)     # 1.05 s, 11 per topic
    reader = BagReader(bag)
    info = describe(reader.metadata, reader.paths)
    assert info['message_count'] == 22 and info['start_ns'] == T0
    by_name = {t['name']: t for t in info['topics']}
    assert by_name['/js']['count'] == 11
    assert by_name['/js']['rate_hz'] == pytest.approx(11 / 1.05)
    text = format_text(info)
    assert 'Messages:          22' in text and 'Topic: /chat | Type: std_msgs/msg/String' in text


def test_service_events_are_listed_as_services():
    bag = RESOURCES / 'rosbag2_tests' / 'bag_with_topics_and_service_events'
    reader = BagReader(bag)
    info = describe(reader.metadata, reader.paths)
    assert [s['name'] for s in info['services']] == ['/test_service1/_service_event',
                                                     '/test_service2/_service_event']
    assert '/events/write_split' in [t['name'] for t in info['topics']]


def test_info_executable_json_and_errors(tmp_path):
    from sma_bringup.runner import executable_path

    exe = str(executable_path('sma_bringup', 'info'))
    single = RESOURCES / 'rosbag2_cpp' / 'only_topics.mcap'
    result = subprocess.run([exe, '--json', str(single)], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)['message_count'] == 7
    result = subprocess.run([exe, str(tmp_path / 'none')], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2 and result.stderr.startswith('info: error: ')
    assert 'Traceback' not in result.stderr
