"""Settings of the flat simulator's DAgger phases (``kind: flat_dagger``; :mod:`toolkit.flat.dagger`)."""

from __future__ import annotations

from pydantic import Field

from toolkit.config import StrictModel


class FlatConfig(StrictModel):
    """The flat simulator's share of a ``flat_dagger`` phase (cloning settings: the phase's ``imitation``)."""

    scenes: int = Field(40, ge=1, le=100_000, description="generated training apartments (the dataset's train stream)")
    episodes_per_scene: int = Field(20, ge=1, le=10_000, description="PointGoal episodes sampled in each")
    episodes_per_round: int = Field(200, ge=1, le=1_000_000, description="episodes driven in each round")
    max_steps: int = Field(300, ge=1, le=100_000, description="steps before an episode times out")
    expert_noise: float = Field(0.1, ge=0, lt=1, description="round 0: share of steps with a random free action")
    workers: int = Field(2, ge=1, le=64, description="processes that drive a round's episodes")
