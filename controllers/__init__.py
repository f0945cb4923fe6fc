"""Steering laws: pure functions from an observation to a yaw acceleration command. Never imports mujoco."""
