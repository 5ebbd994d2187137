"""Telemetry over Zenoh: the key space, the message schemas, the loop's publisher, the
MCAP recorder and the recordings' readers."""
