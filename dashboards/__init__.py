"""The operator's side: the telemetry hub, the web dashboard and the Foxglove bridge."""
