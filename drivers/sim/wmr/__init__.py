"""The differential-drive robot (WMR) of papers 000-001."""
