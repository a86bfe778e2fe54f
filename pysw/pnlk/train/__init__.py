"""Training the PointNet feature network for PointNetLK (``pnlk train``; docs/training.md).

Needs torch; importing :mod:`pnlk.train` itself does not import it.
"""

from __future__ import annotations

from .loop import STAGES, TrainConfig, Trainer, TrainResult, plot_history, train

__all__ = ["STAGES", "TrainConfig", "TrainResult", "Trainer", "plot_history", "train"]
