"""The session side ``telemetry.replay.replay`` uses, as a test stands it in: publishers
that keep what was put on them."""


class Collecting:
    """``publisher(key).put(payload)`` appends ``(key, payload)`` to ``put``."""

    def __init__(self) -> None:
        self.put: list[tuple[str, bytes]] = []

    def publisher(self, k):
        collected = self.put

        class P:
            def put(self, payload):
                collected.append((k, payload))

        return P()
