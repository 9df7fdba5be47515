"""Scenes: validated navigation scenes and formation specs, their files, presets and generator."""

from rantzer_envs.scenes.io import (
    formation_from_dict,
    formation_to_dict,
    load_formation,
    load_nav_scene,
    nav_scene_from_dict,
    nav_scene_to_dict,
)
from rantzer_envs.scenes.model import FormationSpec, NavScene, Obstacle
from rantzer_envs.scenes.presets import (
    NAV_PRESETS,
    forest,
    gap_trap,
    nav_scene,
    paper_fig1,
    paper_fig1_narrow,
    paper_fig2,
    paper_fig2_wide,
    random_scene,
)

__all__ = [
    "NAV_PRESETS",
    "FormationSpec",
    "NavScene",
    "Obstacle",
    "forest",
    "formation_from_dict",
    "formation_to_dict",
    "gap_trap",
    "load_formation",
    "load_nav_scene",
    "nav_scene",
    "nav_scene_from_dict",
    "nav_scene_to_dict",
    "paper_fig1",
    "paper_fig1_narrow",
    "paper_fig2",
    "paper_fig2_wide",
    "random_scene",
]
