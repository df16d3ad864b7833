"""Trials run at once get ROS domains of their own, whatever order they finish in."""

import threading
import time

from unav_ros.trials.cli import DomainPool, MAX_DOMAIN_ID


def test_trials_running_at_once_never_share_a_domain():
    pool = DomainPool(first=MAX_DOMAIN_ID, jobs=2)   # wraps: MAX_DOMAIN_ID, then 1
    lock = threading.Lock()
    holding, seen, clashes = set(), set(), []

    def trial(seconds):
        with pool.domain() as d:
            with lock:
                if d in holding:
                    clashes.append(d)
                holding.add(d)
                seen.add(d)
            time.sleep(seconds)
            with lock:
                holding.discard(d)

    # lengths that finish out of order: by index parity, trials 2 and 4 shared one
    lengths = (0.05, 0.01, 0.3, 0.01, 0.01, 0.05)
    threads = [threading.Thread(target=trial, args=(s,)) for s in lengths]
    for t in threads:
        t.start()
        time.sleep(0.005)
    for t in threads:
        t.join()
    assert clashes == []
    assert seen == {MAX_DOMAIN_ID, 1}
