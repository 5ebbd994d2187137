"""Motor, encoder, current sensor and IMU models, shared by every plant."""
