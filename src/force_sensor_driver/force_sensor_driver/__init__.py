"""Foot load cell: calibration (the paper's Eq. 14) and the voltage -> force driver."""
