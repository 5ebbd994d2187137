"""``rig foxglove``: the Zenoh to Foxglove WebSocket bridge and its layouts."""
