"""CiA 402 motor drives over CAN (CANopen, through the canopen package on python-can)."""
