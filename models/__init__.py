"""Data of mlicut: robot and scene models and scenario files (no code beyond locating them)."""

from pathlib import Path

MODELS_DIR: Path = Path(__file__).resolve().parent
SCENARIOS_DIR: Path = MODELS_DIR / "scenarios"
TRACES_DIR: Path = MODELS_DIR / "traces"
