"""A BEAT reader that takes its time per take, so a test can kill an ingest while workers are busy."""

from __future__ import annotations

import time

from fdtools.formats.beat import BeatReader


class SlowBeatReader(BeatReader):
    name = "slowbeat"

    def load(self, item):
        time.sleep(1.0)
        return super().load(item)
