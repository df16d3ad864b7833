"""Audio outputs: ALSA through ``aplay`` or one WAV file per utterance."""

import io
from pathlib import Path
import re
import shutil
import subprocess
import time
import wave

from unav_ros.fileio import atomic_write_bytes
from unav_ros.speech.engines import SpeechError


def wav_duration(wav_bytes: bytes) -> float:
    """Duration in seconds of a WAV file's bytes."""
    with wave.open(io.BytesIO(wav_bytes)) as w:
        return w.getnframes() / float(w.getframerate())


class AudioOutput:
    """
    Plays WAV bytes on an ALSA device or writes them to a folder.

    ``device``: an ALSA device name (``default``, ``null``, ``hw:1,0``...) or
    ``file:DIR`` to write ``NNNN.wav`` + ``NNNN.txt`` per utterance instead.
    With ``realtime``, writing a file takes as long as playing it would (waiting with
    ``sleep``, e.g. a ROS clock's), so the prompt queue behaves as it does on the headset.
    """

    def __init__(self, device: str = 'default', timeout: float = 60.0,
                 realtime: bool = False, sleep=time.sleep) -> None:
        self.device = device
        self.sleep = sleep
        self.timeout = timeout
        self.realtime = realtime
        self.count = 0
        if device.startswith('file:'):
            self.directory = Path(device[len('file:'):]).expanduser()
            self.directory.mkdir(parents=True, exist_ok=True)
            self.count = len(list(self.directory.glob('*.wav')))
            self.aplay = None
        else:
            self.directory = None
            self.aplay = shutil.which('aplay')
            if self.aplay is None:
                raise SpeechError('aplay not found on PATH (Debian/Ubuntu: apt-get install '
                                  'alsa-utils)')

    def play(self, wav_bytes: bytes, text: str) -> str:
        """Play (or write) one utterance; return where it went."""
        self.count += 1
        if self.directory is not None:
            stem = f'{self.count:04d}'
            atomic_write_bytes(self.directory / f'{stem}.txt', text.encode('utf-8'))
            atomic_write_bytes(self.directory / f'{stem}.wav', wav_bytes)
            if self.realtime:
                self.sleep(wav_duration(wav_bytes))
            return str(self.directory / f'{stem}.wav')
        try:
            done = subprocess.run([self.aplay, '-q', '-D', self.device, '-'], input=wav_bytes,
                                  capture_output=True, timeout=self.timeout, check=False)
        except subprocess.TimeoutExpired as exc:
            raise SpeechError(f'aplay on {self.device} took longer than {self.timeout:g} s') \
                from exc
        if done.returncode != 0:
            message = re.sub(r'\s+', ' ', done.stderr.decode(errors='replace')).strip()
            raise SpeechError(f'aplay -D {self.device} failed: {message}')
        return f'alsa:{self.device}'
