"""Offline data: recorded episodes, scripted collection and Minari datasets."""

from sb3_skip.envs.episode import SOURCES, EpisodeRecord

__all__ = ["SOURCES", "EpisodeRecord"]
