"""Environments of gym-transfer (installed as ``gym_transfer.envs``).

Placeholder: registration is filled in by the environments work.
"""


def register_envs() -> None:
    """Register the package's environments with Gymnasium (idempotent)."""
