"""The one progress implementation (unav_ros.progress.StageProgress)."""

import io

from unav_ros.progress import StageProgress


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_log_lines_on_a_non_terminal_are_throttled_and_end_the_stage():
    """A pipe gets the end line of a quick stage, not one line per step."""
    out = io.StringIO()
    progress = StageProgress(stream=out, interval_s=60.0, unit='view')
    for done in range(101):
        progress('views', done, 100)
    progress('pairs', 0, 0)                  # started, then failed: nothing said
    lines = out.getvalue().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith('views: 100%') and '100/100' in lines[0] and 'view' in lines[0]
    assert '\r' not in out.getvalue()


def test_a_logger_gets_the_lines_and_every_line_after_the_interval():
    """With interval 0 every report is a line, sent to ``write``."""
    got = []
    progress = StageProgress(write=got.append, interval_s=0.0)
    for done in range(4):
        progress('matches', done, 3)
    assert [line.split('|')[0] for line in got] == ['matches:  33%', 'matches:  67%',
                                                    'matches: 100%']


def test_a_terminal_gets_a_bar_with_rate_and_eta():
    """On a terminal tqdm draws the bar (carriage returns, count, ETA) and closes it."""
    out = _Terminal()
    progress = StageProgress(stream=out)
    for done in range(11):
        progress('global', done, 10)
    text = out.getvalue()
    assert '\r' in text and 'global' in text and '10/10' in text
    assert not progress._bars          # finished bars are closed
