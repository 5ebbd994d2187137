"""The robot on its buses: CiA 402 drives on CANopen, the socketcand server, the IMU."""
