"""Shared pytest fixtures for unav_ros tests."""

from pathlib import Path
import sys

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

SHARED_DATA = Path(__file__).resolve().parents[2] / 'shared' / 'data'


# fixtures whose tests start ROS processes or nodes, and those that build a map
ROS_FIXTURES = {'ros_domain', 'ros_client'}
MAP_FIXTURES = {'small_map', 'accuracy_map'}


def pytest_collection_modifyitems(items):
    """
    Mark the tests by what they need, so that ``-m`` can leave them out.

    ``accuracy_map``: the accuracy map; ``slow``: any map built in the session (or in
    the test, marked in its module); ``ros``: a ROS domain of its own (nodes, processes).
    """
    for item in items:
        names = set(getattr(item, 'fixturenames', ()))
        if 'accuracy_map' in names:
            item.add_marker(pytest.mark.accuracy_map)
        if names & MAP_FIXTURES:
            item.add_marker(pytest.mark.slow)
        if names & ROS_FIXTURES:
            item.add_marker(pytest.mark.ros)


@pytest.fixture
def ros_domain():
    """Give this test a private ROS_DOMAIN_ID."""
    from ros_harness import next_domain_id
    return next_domain_id()


@pytest.fixture
def ros_client(ros_domain):
    """Give the test an rclpy node (own context, same private domain), spun in a thread."""
    from ros_harness import RosClient
    client = RosClient(ros_domain)
    yield client
    client.close()


@pytest.fixture(scope='session')
def small_site(tmp_path_factory) -> Path:
    """
    Return the small synthetic site (seed 0), generated once per session.

    Reused across runs from ``$UNAV_SIM_CACHE`` when that is set (keyed by
    seed, size and generator code version).
    """
    import os
    from unav_ros.sim import cached_site
    root = os.environ.get('UNAV_SIM_CACHE') or tmp_path_factory.mktemp('sim')
    return cached_site(root, seed=0, size='small')


@pytest.fixture(scope='session')
def small_map(small_site, tmp_path_factory) -> Path:
    """
    Return the map directory of ``small_site``, built once per session.

    Built with preset ``quick`` (``unav_ros.mapping.presets``: TUM poses, ORB, 6 views
    per panorama); reused across runs from ``$UNAV_MAP_CACHE`` when that is set (keyed
    by site, options and code version).
    """
    import os
    from unav_ros.mapping.sim_maps import cached_map
    root = os.environ.get('UNAV_MAP_CACHE') or tmp_path_factory.mktemp('maps')
    return cached_map(small_site, root, 'quick')


@pytest.fixture(scope='session')
def accuracy_map(small_site, tmp_path_factory) -> Path:
    """
    Return the default-models map of ``small_site`` (the localization accuracy map).

    Built with preset ``default`` (``unav_ros.mapping.presets``: XFeat, a view every 30
    degrees, co-visible pairs; what ``unav map build`` makes), about 2.5 minutes on two
    quiet cores, once per session, reused from ``$UNAV_MAP_CACHE`` when that is set;
    ``$UNAV_TEST_PRESET`` names another preset (``accurate``: LighterGlue over parallel
    pairs, about 17 minutes). With the pose support check the default map localizes
    the small building's queries as well as the accurate one on seeds 0-2 (see README,
    "How a photo is localized"), and the closed-loop trial test passed on it 4 of 4
    times (a fresh build among them); before that check, in one clean-clone run, it
    lost the trial's traveller at a door.
    """
    import os
    import torch
    from unav_ros.mapping.sim_maps import cached_map
    from unav_ros.models.torch_setup import available_cpus
    root = os.environ.get('UNAV_MAP_CACHE') or tmp_path_factory.mktemp('maps')
    # earlier tests' localizers set torch to one thread (process-wide); build with all CPUs
    threads = torch.get_num_threads()
    torch.set_num_threads(available_cpus())
    try:
        return cached_map(small_site, root, os.environ.get('UNAV_TEST_PRESET', 'default'))
    finally:
        torch.set_num_threads(threads)
