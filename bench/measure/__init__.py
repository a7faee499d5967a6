"""Measurement libraries (no argparse): speed (steps/s) and parity (against MuJoCo C)."""
