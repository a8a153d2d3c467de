"""An evaluation figure during training: :class:`ValAlignment` logs ``val/align_kendall`` at every validation.

A Lightning callback (``trainer.callbacks`` of a fit config), here rather than in :mod:`foldlab.callbacks`
because it scores the embedding with this package's metrics.
"""

from __future__ import annotations

from typing import Any

import lightning as L
import numpy as np

from foldlab.embed import Embedder
from foldlab.evaluate.metrics import align_kendall

__all__ = ["ValAlignment"]


class ValAlignment(L.Callback):
    """Logs ``val/align_kendall`` at every validation: each val demo aligned to each expert by TCC's nearest
    neighbours, each camera to the same camera (:func:`foldlab.evaluate.metrics.align_kendall`), averaged:
    the evaluation's ``align_kendall`` figure, on the val split, during training.

    It reads only embeddings and frame order, no labels, so a run may also select checkpoints by it. It sees
    what validation's ``frac_pos_closer`` does not: that compares frames of one demo a few tenths of a second
    apart, which a camera's blur, shake and compression leave orderable while the same stage of the task
    lands elsewhere in every demo (README "Training", nineteenth round: 0.92 against an alignment of 0.34).

    Args:
        max_demos: val demos embedded (the first ones; all experts are), to bound its cost: about
            ``(max_demos + experts) x frames x cameras`` images at every validation.
        batch_size: images per forward pass.
    """

    def __init__(self, max_demos: int = 10, batch_size: int = 256) -> None:
        if isinstance(max_demos, bool) or not isinstance(max_demos, int) or max_demos < 1:
            raise ValueError(f"ValAlignment: max_demos must be a whole number >= 1; got {max_demos!r}")
        if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
            raise ValueError(f"ValAlignment: batch_size must be a whole number >= 1; got {batch_size!r}")
        self.max_demos, self.batch_size = max_demos, batch_size

    def on_validation_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if trainer.sanity_checking:
            return
        value = self.measure(trainer.datamodule, pl_module)
        if value is not None:
            pl_module.log("val/align_kendall", value, batch_size=1)

    def measure(self, datamodule: Any, module: L.LightningModule) -> float | None:
        """The mean ``align_kendall`` of the val demos (``datamodule.val_ids``) against the experts, with
        ``module``'s embedding (None without experts or val demos other than them)."""
        index, cache = datamodule.index, datamodule.cache
        experts = [i for i in index.experts if i in index.demos]
        demos = [i for i in datamodule.val_ids if i not in experts][: self.max_demos]
        if not experts or not demos:
            return None
        was_training = module.training
        try:  # the inference embedder (eval mode, batched), on the frames validation reads
            embedder = Embedder(module, cache.size, device=str(module.device), batch_size=self.batch_size)
            emb = {i: embedder.embed_frames(np.array(cache.frames(i))) for i in experts + demos}
        finally:
            module.train(was_training)
        cameras = range(len(emb[demos[0]]))
        taus = [align_kendall(emb[d][v], emb[e][v]) for d in demos for e in experts for v in cameras]
        finite = [t for t in taus if np.isfinite(t)]
        return float(np.mean(finite)) if finite else None
