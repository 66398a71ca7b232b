"""An exponential-moving-average teacher for the ``target="teacher"`` variant of L_u (docs/design.md §8).

Owns `EMATeacher`: a frozen copy of a student module whose parameters track the student's by
θ_t ← decay·θ_t + (1 − decay)·θ_s (Mean Teacher, Tarvainen & Valpola 2017). Buffers (batch-norm
statistics) are copied as they are. The teacher never receives gradients.
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from simgrasp.core.errors import InputError


class EMATeacher(nn.Module):
    """EMA copy of `student`; call `update(student, decay)` after each optimizer step."""

    def __init__(self, student: nn.Module) -> None:
        super().__init__()
        self.module = copy.deepcopy(student)
        for p in self.module.parameters():
            p.requires_grad_(False)
        self.module.eval()

    def train(self, mode: bool = True) -> EMATeacher:
        # The teacher always predicts in eval mode (running BN statistics, no dropout).
        super().train(mode)
        self.module.eval()
        return self

    @torch.no_grad()
    def update(self, student: nn.Module, decay: float = 0.999) -> None:
        """θ_t ← decay·θ_t + (1 − decay)·θ_s for parameters; buffers are copied."""
        if not 0.0 <= decay <= 1.0:
            raise InputError(f"decay={decay} must lie in [0, 1] (typical: 0.99-0.9999)")
        t_params = dict(self.module.named_parameters())
        for name, p_s in student.named_parameters():
            if name not in t_params:
                raise InputError(f"student parameter {name!r} is not in the teacher; build the teacher "
                                 "from the same architecture")
            t_params[name].mul_(decay).add_(p_s.detach(), alpha=1.0 - decay)
        t_bufs = dict(self.module.named_buffers())
        for name, b_s in student.named_buffers():
            if name in t_bufs:
                t_bufs[name].copy_(b_s)

    @torch.no_grad()
    def forward(self, *args, **kwargs):
        return self.module(*args, **kwargs)
