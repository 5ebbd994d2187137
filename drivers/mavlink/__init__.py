"""An IMU over MAVLink (pymavlink): decoder and the emulator's encoder."""
