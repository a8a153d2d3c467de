"""Loggers with foldlab's defaults: W&B offline unless the user asks for online (no account needed)."""

from __future__ import annotations

import os
from typing import Any

from lightning.pytorch.loggers import WandbLogger as _LightningWandbLogger


class WandbLogger(_LightningWandbLogger):
    """Lightning's ``WandbLogger``, offline by default.

    ``offline=None`` (the default) follows ``WANDB_MODE``: online only when it is ``online`` or ``run``,
    so a run never needs an account or the network unless asked for. Runs synced later with ``wandb sync``.
    """

    def __init__(
        self,
        name: str | None = None,
        save_dir: str = ".",
        project: str = "foldlab",
        group: str | None = None,
        offline: bool | None = None,
        log_model: bool = False,
        **kwargs: Any,
    ) -> None:
        if offline is None:
            offline = os.environ.get("WANDB_MODE", "offline") not in ("online", "run")
        os.makedirs(save_dir, exist_ok=True)
        super().__init__(
            name=name, save_dir=save_dir, project=project, group=group, offline=offline, log_model=log_model,
            **kwargs,
        )
