"""stressbot_gym.usage.sigterm_as_interrupt: SIGTERM stops long work as Ctrl-C does, only inside."""

from __future__ import annotations

import os
import signal

import pytest

from stressbot_gym.usage import sigterm_as_interrupt


def test_sigterm_raises_keyboard_interrupt_inside_and_the_handler_comes_back() -> None:
    seen: list[int] = []
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: seen.append(signum))
    try:
        with pytest.raises(KeyboardInterrupt), sigterm_as_interrupt():
            os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGTERM)  # the handler from before the block again
        assert seen == [signal.SIGTERM]
    finally:
        signal.signal(signal.SIGTERM, previous)
