"""The robust L_m on a hand-made batch: L_u acts on exactly the hidden rows of the heads the paper names
(ApproachNet's view scores, OperationNet's angle, score and width), never on rows that were never
labelled, never on ToleranceNet; and the gate diagnostic (coverage of hidden rows, pseudo-label accuracy
against the hidden truth) on a hand-computed example."""

from __future__ import annotations

import torch

from simgrasp.data.grid import IGNORE, MISSING
from simgrasp.losses.spec import RobustPaper, loss_from_name
from simgrasp.train.config import TrainConfig
from simgrasp.train.loss import LU_HEADS, EpochMetrics, gate_counts, graspnet_loss, head_rows

# One sample, 3 seeds: seed 0 an object seed whose labels the overlay hid (observed MISSING, clean known),
# seed 1 an object seed with no grasp point in reach (MISSING in both versions: never labelled),
# seed 2 a background seed (IGNORE). One depth, two angle classes, two template views.
B, S, D, A, V, K = 1, 3, 1, 2, 2, 3


def _codes(hidden, never, ignore, shape):
    """(1, 3, *shape) codes: seed 0 `hidden`, seed 1 `never`, seed 2 `ignore` (each a scalar code)."""
    return torch.stack([torch.full(shape, v, dtype=torch.long) for v in (hidden, never, ignore)])[None]


def _targets() -> dict[str, torch.Tensor]:
    t = {"objectness": torch.tensor([[1, 1, 0]]), "source": _codes(1, 1, IGNORE, (D, A)),
         "labeled_seed": torch.tensor([[True, False, False]]), "object_seed": torch.tensor([[True, True, False]])}
    for version, seed0 in (("obs", MISSING), ("clean", None)):
        def c(clean_value, shape, v=version, s0=seed0):
            return _codes(clean_value if s0 is None else s0, MISSING, IGNORE, shape)

        t[f"view_{version}"] = c(2, (V,))
        t[f"angle_{version}"] = c(1, (D,))
        t[f"cell_{version}"] = c(1, (D,))
        for k in ("bscore", "bwidth", "btol"):
            t[f"{k}_{version}"] = c(2, (D,))
        for k in ("score", "width", "tol"):
            t[f"{k}_{version}"] = c(2, (D, A))
    return t


def _outputs() -> dict[str, torch.Tensor]:
    """Confident logits everywhere (softmax max ≈ 1 > every γ): class 2 on the score/width/tol/view bins,
    angle class 1, so every hidden row is confident, predicted graspable, and pseudo-labelled right."""
    def conf(shape, cls):
        z = torch.full((*shape, K), -10.0)
        z[..., cls] = 10.0
        return z.requires_grad_(True)

    angle = torch.full((B, S, D, A), -10.0)
    angle[..., 1] = 10.0
    return {"objectness_logits": torch.tensor([[[-5.0, 5.0], [-5.0, 5.0], [5.0, -5.0]]], requires_grad=True),
            "view_logits": conf((B, S, V), 2), "angle_logits": angle.requires_grad_(True),
            "score_logits": conf((B, S, D, A), 2), "width_logits": conf((B, S, D, A), 2),
            "tolerance_logits": conf((B, S, D, A), 2)}


def _grads(loss_name: str) -> dict[str, torch.Tensor]:
    out, t = _outputs(), _targets()
    cfg = TrainConfig(loss=loss_from_name(loss_name, {"gamma": 0.5} if loss_name != "baseline" else {}))
    total, _ = graspnet_loss(out, t, cfg)
    total.backward()
    return {k: v.grad.abs().reshape(B, S, -1).sum(-1)[0]
            for k, v in out.items()}


def test_hidden_rows_are_exactly_the_rows_the_overlay_hid():
    rows = head_rows(_outputs(), _targets(), "best-angle")
    for head in ("view", "angle", "score", "width", "tol"):
        r = rows[head]
        per_seed = r.hidden.reshape(S, -1).any(-1).tolist()
        assert per_seed == [True, False, False], head  # seed 1 (never labelled) is not hidden
        # never-labelled and background rows are out of every loss
        assert not bool(r.mask.reshape(S, -1)[1:].any()), head
        assert bool((r.truth.reshape(S, -1)[0] >= 0).all()), head


def test_lu_acts_on_hidden_rows_of_approachnet_and_operationnet_only():
    g = _grads("robust-paper")
    for head, key in (("view", "view_logits"), ("angle", "angle_logits"), ("score", "score_logits"),
                      ("width", "width_logits")):
        assert head in LU_HEADS
        assert float(g[key][0]) > 0.0, head  # the hidden seed gets L_u's gradient
        assert float(g[key][1]) == 0.0 and float(g[key][2]) == 0.0, head  # never labelled, background: none
    assert float(g["tolerance_logits"].sum()) == 0.0  # ToleranceNet: no L_u (its only rows are hidden)
    # The baseline masks the hidden rows: no gradient on any grasp head of this batch.
    b = _grads("baseline")
    for key in ("view_logits", "angle_logits", "score_logits", "width_logits", "tolerance_logits"):
        assert float(b[key].sum()) == 0.0, key


def test_gate_counts_hand_computed():
    # 5 rows, C = 3. softmax maxima: row 0 ≈ 0.9995 (class 0), row 1 = 1/3 (uniform), row 2 ≈ 0.9995
    # (class 2), row 3 ≈ 0.9995 (class 1), row 4 ≈ 0.9995 (class 0) but not a row L_u takes.
    logits = torch.tensor([[8.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 8.0], [0.0, 8.0, 0.0], [8.0, 0.0, 0.0]])
    truth = torch.tensor([0, 1, 1, IGNORE, 0])  # row 2's pseudo-label is wrong; row 3 has no clean label
    rows = torch.tensor([True, True, True, True, False])
    c = gate_counts(logits, truth, rows, gamma=0.9)
    # judged: rows 0 and 2 (row 3 has no clean label); positive (clean class > 0): row 2 only, wrong
    assert c == {"rows": 4, "confident": 3, "judged": 2, "correct": 1, "judged_pos": 1, "correct_pos": 0}
    assert gate_counts(logits, truth, rows, gamma=0.2) == {"rows": 4, "confident": 4, "judged": 3, "correct": 1,
                                                           "judged_pos": 2, "correct_pos": 0}
    assert gate_counts(logits, truth, rows, gamma=0.9999)["confident"] == 0


def test_epoch_metrics_report_coverage_and_accuracy_per_head():
    out, t = _outputs(), _targets()
    cfg = TrainConfig(loss=RobustPaper(gamma=0.5))
    total, terms = graspnet_loss(out, t, cfg)
    m = EpochMetrics()
    m.add(total.detach(), {k: v.detach() for k, v in terms.items()}, out, t)
    s = m.summary()
    # seed 0's rows: V = 2 view rows, D = 1 angle / score / width row; all confident and right.
    assert (s["lu_rows_view"], s["lu_rows_angle"], s["lu_rows_score"], s["lu_rows_tol"]) == (2, 1, 1, 1)
    for head in LU_HEADS:
        assert s[f"lu_cover_{head}"] == 1.0 and s[f"lu_acc_{head}"] == 1.0, head
        assert s[f"lu_cover_{head}_g0.95"] == 1.0, head
    assert s["hidden_informative_angle"] == 1.0 and s["hidden_informative_view"] == 1.0


def test_head_gamma_overrides_the_gate_per_head():
    out, t = _outputs(), _targets()
    z = torch.zeros_like(out["view_logits"])
    z[..., 2] = 1.0  # softmax max e / (e + 2) = 0.576: kept at γ 0.5, not at 0.9
    out["view_logits"] = z.requires_grad_(True)
    cfg = TrainConfig(loss=RobustPaper(gamma=0.5), head_gamma=(("view", 0.9),))
    assert cfg.loss_record["head_gamma"] == {"view": 0.9}
    total, terms = graspnet_loss(out, t, cfg)
    m = EpochMetrics()
    m.add(total.detach(), {k: v.detach() for k, v in terms.items()}, out, t)
    s = m.summary()
    assert s["lu_cover_view"] == 0.0 and s["lu_cover_view_g0.5"] == 1.0 and s["lu_cover_score"] == 1.0
    assert float(terms["view"].detach()) == 0.0 and float(terms["score"].detach()) > 0.0
    base, _ = graspnet_loss(out, t, cfg.replace(head_gamma=()))
    assert float(base.detach()) > float(total.detach())  # at γ 0.5 the view rows take L_u
    import pytest

    from simgrasp.core.errors import ConfigError

    with pytest.raises(ConfigError, match="head_gamma"):
        TrainConfig(head_gamma=(("view", 0.9),))
    with pytest.raises(ConfigError, match="head_gamma"):
        TrainConfig(loss=RobustPaper(), head_gamma=(("tol", 0.9),))
