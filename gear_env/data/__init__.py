"""Datasets: recipes (TOML), a Zarr v3 store, a parallel/distributed builder, numpy and torch readers."""

from gear_env.data.build import build_dataset
from gear_env.data.read import FAULT_CLASSES, DatasetSplit, GearDataset, open_split, summary
from gear_env.data.recipe import Recipe, RecipeError, load_recipe
from gear_env.data.store import LABEL_FIELDS, Store

__all__ = [
    "FAULT_CLASSES",
    "LABEL_FIELDS",
    "DatasetSplit",
    "GearDataset",
    "Recipe",
    "RecipeError",
    "Store",
    "build_dataset",
    "load_recipe",
    "open_split",
    "summary",
]
