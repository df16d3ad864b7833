"""
Play a bag into a running ROS graph with its original timing (``unav bag play``).

The rclpy part; :mod:`unav_ros.bag.play` holds the ROS-free constants and
:class:`~unav_ros.bag.play.PlayStats`.

Each message is published (as its stored CDR bytes) at its bag time relative
to the bag's first message, divided by ``rate``. Image topics use sensor-data
QoS; other topics the reliability and durability they were recorded with.
:meth:`BagPlayer.wait_for_subscribers` waits until the topics have
subscribers, so a test or demo does not lose the first frames to discovery.

With ``clock_hz`` (``unav bag play --clock [HZ]``, as ``ros2 bag play --clock``:
40 Hz when no value is given) the player is a ROS time source: it publishes
the bag's time as it plays on ``/clock`` (rosgraph_msgs/Clock, best effort,
keep last 1, as rclcpp's ``ClockQoS``), so nodes started with
``use_sim_time:=true`` run on the bag's time. ``clock_topics`` /
``clock_topics_all`` (``--clock-topics`` / ``--clock-topics-all``) also publish
it right before each message of those topics. The clock starts at the first
message's time, published :data:`CLOCK_LEAD_S` before that message goes out
(the nodes have the bag's time when it arrives), never goes back within a pass,
stops at the bag's last message and starts again from the bag's beginning on each
pass of ``loop`` (a jump back in time for the nodes).
"""

import logging
from pathlib import Path
import threading
import time
from typing import Any, Dict, Iterable, List, Optional, Union

from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from unav_ros.bag.bagfile import bag_info, BagError, read_bag_raw
from unav_ros.bag.msgtypes import is_image_type, message_class, normalize_topic
from unav_ros.bag.play import CLOCK_LEAD_S, CLOCK_TOPIC, PlayStats, SETTLE_S
from unav_ros.ros.client import RosClient
from unav_ros.ros.messages import ns_to_stamp
from unav_ros.ros.qos import play_qos

LOG = logging.getLogger(__name__)
PathLike = Union[str, Path]


def clock_qos() -> Any:
    """Return the QoS of ``/clock``: rclcpp's ``ClockQoS`` (best effort, keep last 1)."""
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


class PlaybackClock:
    """The bag's time during a pass, published on ``/clock`` by ``node``."""

    def __init__(self, node: Any, rate: float) -> None:
        self._clock_cls = Clock
        self.publisher = node.create_publisher(Clock, CLOCK_TOPIC, clock_qos())
        self.rate = rate
        self.published = 0
        self._lock = threading.Lock()
        self._origin: Optional[tuple] = None  # (monotonic s, bag ns) at the same moment
        self._end_ns = 0
        self._last_ns: Optional[int] = None

    @property
    def running(self) -> bool:
        """Tell whether a pass is playing (the clock has a time)."""
        return self._origin is not None

    def start(self, origin_s: float, origin_ns: int, first_ns: int, end_ns: int) -> None:
        """
        Begin a pass: bag time ``origin_ns`` is monotonic ``origin_s``; show ``first_ns``.

        The clock runs no further than ``end_ns``, the bag's last message.
        """
        with self._lock:
            self._origin, self._last_ns = (origin_s, int(origin_ns)), None
            self._end_ns = int(end_ns)
        self.publish(first_ns)

    def stop(self) -> None:
        """End the pass: nothing is published until the next :meth:`start`."""
        with self._lock:
            self._origin = None

    def now_ns(self) -> Optional[int]:
        """Return the bag time now, at most the bag's end (None between passes)."""
        origin = self._origin
        if origin is None:
            return None
        return min(origin[1] + round((time.monotonic() - origin[0]) * self.rate * 1e9),
                   self._end_ns)

    def publish(self, stamp_ns: Optional[int] = None) -> None:
        """Publish ``stamp_ns`` (default: the bag time now), never less than the last one."""
        with self._lock:
            if self._origin is None:
                return
            if stamp_ns is None:
                stamp_ns = self.now_ns()
            if self._last_ns is not None and stamp_ns < self._last_ns:
                stamp_ns = self._last_ns
            self._last_ns = stamp_ns
            self.publisher.publish(self._clock_cls(clock=ns_to_stamp(stamp_ns)))
            self.published += 1


class BagPlayer:
    """Publishers for a bag's topics on ``node``; :meth:`play` publishes the messages."""

    def __init__(self, node: Any, bag: PathLike, topics: Optional[Iterable[str]] = None,
                 rate: float = 1.0, loop: bool = False, clock_hz: float = 0.0,
                 clock_topics: Optional[Iterable[str]] = None,
                 clock_topics_all: bool = False) -> None:
        if not rate > 0:
            raise BagError(f'{bag}: playback rate must be positive, got {rate}')
        if clock_hz < 0:
            raise BagError(f'{bag}: the /clock frequency must be positive, got {clock_hz}')
        self.bag, self.rate, self.loop = Path(bag), float(rate), loop
        self.info = bag_info(bag)
        wanted = None if topics is None else [normalize_topic(t) for t in topics]
        unknown = [t for t in wanted or [] if t not in self.info.topics]
        if unknown:
            raise BagError(f'{bag}: no topic {", ".join(unknown)} in the bag '
                           f'(it has {", ".join(self.info.topics) or "none"})')
        self.topics = [t for t in self.info.topics if wanted is None or t in wanted]
        self.clock_hz = float(clock_hz)
        clock_topics = [normalize_topic(t) for t in clock_topics or []]
        not_played = [t for t in clock_topics if t not in self.topics]
        if not_played:
            raise BagError(f'{bag}: clock topic {", ".join(not_played)} is not played '
                           f'(playing {", ".join(self.topics)})')
        self.clock_topics = set(self.topics if clock_topics_all else clock_topics)
        if CLOCK_TOPIC in self.topics and (self.clock_hz > 0 or self.clock_topics):
            raise BagError(f'{bag}: the bag has a /clock topic of its own; play it without '
                           '--clock, or leave /clock out with --topics')
        self.publishers: Dict[str, Any] = {}
        for topic in self.topics:
            summary = self.info.topics[topic]
            self.publishers[topic] = node.create_publisher(
                message_class(summary.msgtype), topic, play_qos(summary.msgtype,
                                                                summary.offered_qos))
        self.clock: Optional[PlaybackClock] = None
        if self.clock_hz > 0 or self.clock_topics:
            self.clock = PlaybackClock(node, self.rate)

    def default_wait_topics(self) -> List[str]:
        """Topics to wait for by default: the image topics, or all when the bag has none."""
        images = [t for t in self.topics if is_image_type(self.info.topics[t].msgtype)]
        return images or list(self.topics)

    def _publisher(self, topic: str) -> Optional[Any]:
        if topic == CLOCK_TOPIC and self.clock is not None:
            return self.clock.publisher
        return self.publishers.get(topic)

    def wait_for_subscribers(self, timeout_s: float, topics: Optional[Iterable[str]] = None,
                             settle_s: float = SETTLE_S) -> List[str]:
        """
        Wait until each of ``topics`` (default :meth:`default_wait_topics`) has a subscriber.

        Then wait ``settle_s`` more, for the subscribers to match the publishers too.
        ``clock`` may be among ``topics`` when the player publishes ``/clock``.

        :returns: the topics that still have none after ``timeout_s`` (logged as a warning).
        :raises BagError: a topic that is not played.
        """
        topics = [normalize_topic(t) for t in topics] if topics is not None \
            else self.default_wait_topics()
        unknown = [t for t in topics if self._publisher(t) is None]
        if unknown:
            raise BagError(f'{self.bag}: cannot wait for subscribers on {", ".join(unknown)}: '
                           f'not played (playing {", ".join(self.topics)}'
                           f'{" and clock" if self.clock is not None else ""})')
        deadline = time.monotonic() + timeout_s
        while True:
            waiting = [t for t in topics if self._publisher(t).get_subscription_count() == 0]
            if not waiting or time.monotonic() >= deadline:
                break
            time.sleep(0.02)
        if waiting:
            LOG.warning('no subscriber on %s after %.1f s; playing anyway',
                        ', '.join(waiting), timeout_s)
        else:
            time.sleep(settle_s)
        return waiting

    def play(self, stop: Optional[threading.Event] = None) -> PlayStats:
        """Publish the bag (again and again with ``loop``) until its end or ``stop`` is set."""
        stop = stop or threading.Event()
        stats = PlayStats()
        began = time.monotonic()
        done = threading.Event()
        ticker = None
        if self.clock is not None and self.clock_hz > 0:
            ticker = threading.Thread(target=self._tick, args=(done, stop), daemon=True,
                                      name='unav_bag_clock')
            ticker.start()
        try:
            while not stop.is_set():
                self._play_once(stop, stats)
                stats.passes += 1
                if not self.loop or stats.published == 0:
                    break
        finally:
            done.set()
            if ticker is not None:
                ticker.join()
        stats.wall_s = time.monotonic() - began
        stats.clock_published = self.clock.published if self.clock is not None else 0
        return stats

    def _tick(self, done: threading.Event, stop: threading.Event) -> None:
        """Publish the clock ``clock_hz`` times a second while a pass plays."""
        period = 1.0 / self.clock_hz
        while not done.wait(period) and not stop.is_set():
            self.clock.publish()

    def _play_once(self, stop: threading.Event, stats: PlayStats) -> None:
        t0 = None
        try:
            for message in read_bag_raw(self.bag, self.topics):
                offset_s = (message.stamp_ns - self.info.start_ns) / 1e9 / self.rate
                if t0 is None:  # the clock starts at the first message, once the bag is open
                    lead = CLOCK_LEAD_S if self.clock is not None else 0.0
                    t0 = time.monotonic() + lead - offset_s
                    if self.clock is not None:
                        self.clock.start(t0, self.info.start_ns, message.stamp_ns,
                                         self.info.start_ns + self.info.duration_ns)
                due = t0 + offset_s
                delay = due - time.monotonic()
                if delay > 0 and stop.wait(delay):
                    return
                if stop.is_set():
                    return
                stats.max_late_s = max(stats.max_late_s, time.monotonic() - due)
                if message.topic in self.clock_topics:
                    self.clock.publish(message.stamp_ns)
                self.publishers[message.topic].publish(message.data)
                stats.published += 1
        finally:
            if self.clock is not None:
                self.clock.stop()


def play_bag(bag: PathLike, *, node: Any = None, rate: float = 1.0, loop: bool = False,
             topics: Optional[Iterable[str]] = None, wait_for_subscribers_s: float = 0.0,
             wait_topics: Optional[Iterable[str]] = None, domain_id: Optional[int] = None,
             stop: Optional[threading.Event] = None, linger_s: float = 0.5,
             clock_hz: float = 0.0, clock_topics: Optional[Iterable[str]] = None,
             clock_topics_all: bool = False, settle_s: float = SETTLE_S) -> PlayStats:
    """
    Play ``bag`` through rclpy with its original timing (scaled by ``rate``).

    :param node: publish on this node; default: a :class:`~unav_ros.ros.client.RosClient`
        of its own on ``domain_id`` (default: ``ROS_DOMAIN_ID``), closed at the end.
    :param wait_for_subscribers_s: first wait up to this long for subscribers on
        ``wait_topics`` (default: the image topics, or all topics).
    :param settle_s: once they are there, wait this long more before the first message:
        a subscriber in another process may not have matched the publisher yet, and a
        best-effort message sent before it has is lost (like ``ros2 bag play --delay``).
    :param stop: set it to end the playback early (e.g. from another thread).
    :param linger_s: keep the publishers this long after the last message, so
        reliable messages still in flight are delivered.
    :param clock_hz: publish the bag's time on ``/clock`` this many times a second
        (0: no ``/clock``), for nodes with ``use_sim_time``.
    :param clock_topics: also publish ``/clock`` right before each message of these
        topics (``clock_topics_all``: of every topic).
    """
    options = {'rate': rate, 'loop': loop, 'topics': topics, 'wait_s': wait_for_subscribers_s,
               'wait_topics': wait_topics, 'stop': stop, 'linger_s': linger_s,
               'clock_hz': clock_hz, 'clock_topics': clock_topics,
               'clock_topics_all': clock_topics_all, 'settle_s': settle_s}
    if node is not None:
        return _play_on(node, bag, **options)
    client = RosClient(domain_id, 'unav_bag_player', isolated=False)
    try:
        return _play_on(client.node, bag, **options)
    finally:
        client.close()


def _play_on(node, bag, *, rate, loop, topics, wait_s, wait_topics, stop, linger_s, clock_hz,
             clock_topics, clock_topics_all, settle_s) -> PlayStats:
    player = BagPlayer(node, bag, topics, rate, loop, clock_hz, clock_topics, clock_topics_all)
    try:
        if wait_s > 0:
            player.wait_for_subscribers(wait_s, wait_topics, settle_s)
        clock = ''
        if player.clock is not None:
            clock = ', /clock' + (f' at {player.clock_hz:g} Hz' if player.clock_hz > 0 else '') \
                + (' before messages' if player.clock_topics else '')
        count = sum(player.info.topics[t].message_count for t in player.topics)
        LOG.info('playing %s (%d messages on %s) at rate %g%s', bag, count,
                 ', '.join(player.topics), rate, clock)
        stats = player.play(stop)
        time.sleep(linger_s)
        return stats
    finally:
        for publisher in player.publishers.values():
            node.destroy_publisher(publisher)
        if player.clock is not None:
            node.destroy_publisher(player.clock.publisher)
