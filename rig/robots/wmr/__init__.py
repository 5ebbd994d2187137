"""The differential-drive robot (WMR) of papers 000-001: its kind and its recorded runs."""
