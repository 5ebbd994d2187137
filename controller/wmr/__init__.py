"""The differential-drive robot (WMR) of papers 000-001: its references, odometry, the
laws of Eq. 43-47 and the six schemes composed from them."""
