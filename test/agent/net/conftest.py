import pytest


class FakeClock:
    """The two members of env.Clock that nets use."""

    def __init__(self, frame: int = 0):
        self.frame = frame
        self.opt_step = 0

    def tick_opt(self) -> None:
        self.opt_step += 1


@pytest.fixture
def clock() -> FakeClock:
    return FakeClock()
