"""Loss values against numbers computed by hand (numpy) on small explicit tensors."""

import math

import numpy as np
import pytest
import torch

from simgrasp.core.errors import InputError
from simgrasp.losses import (
    DEFAULT_ROBUST,
    LOSSES,
    ROBUST_VARIANTS,
    cross_entropy,
    generalized_cross_entropy,
    hard_pseudo_label_loss,
    label_smoothing_cross_entropy,
    label_smoothing_targets,
    missing_label_loss,
    noisy_label_loss,
    resolve_loss,
    soft_pseudo_targets,
    symmetric_cross_entropy,
)

torch.set_num_threads(1)

Z_LAB = np.array([[2.0, 0.5, -1.0], [0.0, 1.0, 0.3]])
Y_LAB = np.array([0, 2])
Z_UNL = np.array([[4.0, 0.0, 0.0], [0.2, 0.1, 0.0], [-3.0, 3.5, 0.0]])


def np_softmax(z):
    e = np.exp(z - z.max(axis=1, keepdims=True))
    return e / e.sum(axis=1, keepdims=True)


def t(a, dtype=torch.float64):
    return torch.tensor(a, dtype=dtype)


def test_soft_pseudo_targets_hand_values_and_sum():
    s = soft_pseudo_targets(t([[0.7, 0.2, 0.1]]), xi=0.8)
    # off-label weight (1 - 0.8)/(3 - 1) = 0.1: ŝ = 0.8 p + 0.1 (1 - p)
    np.testing.assert_allclose(s.numpy(), [[0.59, 0.24, 0.17]], atol=1e-12)
    g = torch.Generator().manual_seed(0)
    for c in (2, 5, 300):
        p = torch.softmax(torch.randn(7, c, generator=g, dtype=torch.float64), 1)
        for xi in (0.0, 0.3, 0.9, 1.0):
            np.testing.assert_allclose(soft_pseudo_targets(p, xi).sum(1).numpy(), 1.0, atol=1e-12)
    assert torch.equal(soft_pseudo_targets(p, 1.0), p)
    with pytest.raises(InputError):
        soft_pseudo_targets(p, 1.5)


def test_label_smoothing_targets_hand_values():
    s = label_smoothing_targets(torch.tensor([2, 0]), 4, delta=0.7)
    np.testing.assert_allclose(s.numpy(), [[0.1, 0.1, 0.7, 0.1], [0.7, 0.1, 0.1, 0.1]], atol=1e-7)


@pytest.mark.parametrize("target", ["paper", "hard"])
def test_missing_label_loss_hand_values(target):
    gamma, xi, l1, l2, c = 0.6, 0.8, 0.7, 0.4, 3
    p_lab, p_unl = np_softmax(Z_LAB), np_softmax(Z_UNL)
    l_w = -np.mean(np.log(p_lab[np.arange(2), Y_LAB]))
    base = p_unl if target == "paper" else np.eye(c)[p_unl.argmax(1)]
    s_hat = xi * base + (1 - xi) / (c - 1) * (1 - base)
    per = -(s_hat * np.log(p_unl)).sum(1)
    mask = p_unl.max(1) > gamma  # rows 0 and 2 are confident, row 1 is not
    assert mask.tolist() == [True, False, True]
    l_u = (mask * per).sum() / 3  # mean over ALL unlabeled rows
    loss, comps = missing_label_loss(t(Z_LAB), torch.tensor(Y_LAB), t(Z_UNL), gamma, xi, l1, l2,
                                     target=target, return_components=True)
    assert loss.item() == pytest.approx(l1 * l_w + l2 * l_u, rel=1e-10)
    assert comps.l_w == pytest.approx(l_w) and comps.l_u == pytest.approx(l_u)
    assert comps.mask_rate == pytest.approx(2 / 3) and comps.n_unlabeled == 3 and comps.n_labeled == 2


def test_missing_label_loss_teacher_uses_teacher_probabilities():
    z_t = np.array([[0.0, 5.0, 0.0], [0.0, 0.0, 0.1], [0.0, 0.0, 6.0]])
    p_t, p_s = np_softmax(z_t), np_softmax(Z_UNL)
    xi, gamma = 0.9, 0.5
    s_hat = xi * p_t + (1 - xi) / 2 * (1 - p_t)
    mask = p_t.max(1) > gamma  # mask from the teacher (the source of the targets)
    l_u = (mask * -(s_hat * np.log(p_s)).sum(1)).sum() / 3
    loss = missing_label_loss(t(Z_LAB), torch.tensor(Y_LAB), t(Z_UNL), gamma, xi, 0.0, 1.0,
                              target="teacher", teacher_logits=t(z_t))
    assert loss.item() == pytest.approx(l_u, rel=1e-10)
    with pytest.raises(InputError):
        missing_label_loss(t(Z_LAB), torch.tensor(Y_LAB), t(Z_UNL), target="teacher")
    with pytest.raises(InputError):
        missing_label_loss(t(Z_LAB), torch.tensor(Y_LAB), t(Z_UNL), target="sharpen")


def test_gamma_mask_behaviour():
    z = t([[3.0, 0.0], [0.1, 0.0]])  # max p = 0.953 and 0.525
    none = missing_label_loss(t(Z_LAB[:, :2]), torch.tensor([0, 1]), z, gamma=0.99, xi=0.9,
                              lambda1=0.0, return_components=True)
    assert none[0].item() == 0.0 and none[1].mask_rate == 0.0
    one = missing_label_loss(t(Z_LAB[:, :2]), torch.tensor([0, 1]), z, gamma=0.9, xi=0.9, lambda1=0.0)
    p = np_softmax(z.numpy())[0]
    s = 0.9 * p + 0.1 * (1 - p)
    assert one.item() == pytest.approx(-(s * np.log(p)).sum() / 2)  # denominator: both rows
    all_ = missing_label_loss(t(Z_LAB[:, :2]), torch.tensor([0, 1]), z, gamma=0.0, xi=0.9, lambda1=0.0,
                              return_components=True)
    assert all_[1].mask_rate == 1.0
    # strict inequality max p > γ, as μ(x > 0) in the paper
    half = missing_label_loss(t(Z_LAB[:, :2]), torch.tensor([0, 1]), t([[0.0, 0.0]]), gamma=0.5, xi=0.9,
                              lambda1=0.0)
    assert half.item() == 0.0


def test_noisy_label_loss_hand_values_and_closed_form():
    z, y, delta, a1, a2, c = t(Z_LAB), torch.tensor(Y_LAB), 0.8, 0.6, 1.3, 3
    p = np_softmax(Z_LAB)
    s = np.full((2, c), (1 - delta) / (c - 1))
    s[np.arange(2), Y_LAB] = delta
    l_ce = -(s * np.log(p)).sum(1)
    l_rce = -(p * np.log(s)).sum(1)
    p_y = p[np.arange(2), Y_LAB]
    closed = -math.log(delta) + (1 - p_y) * math.log(delta * (c - 1) / (1 - delta))
    np.testing.assert_allclose(l_rce, closed, rtol=1e-12)  # docs/design.md §8 closed form
    got = noisy_label_loss(z, y, delta, a1, a2)
    assert got.item() == pytest.approx(np.mean(a1 * l_ce + a2 * l_rce), rel=1e-10)
    rce_only = noisy_label_loss(z, y, delta, 0.0, 1.0, reduction="none")
    np.testing.assert_allclose(rce_only.numpy(), closed, rtol=1e-10)


def test_noisy_label_loss_closed_form_random():
    g = torch.Generator().manual_seed(1)
    for c in (2, 12, 50):
        z = torch.randn(20, c, generator=g, dtype=torch.float64) * 3
        y = torch.randint(0, c, (20,), generator=g)
        for delta in (0.3, 0.7, 0.95, 0.999):
            p_y = torch.softmax(z, 1)[torch.arange(20), y]
            closed = -math.log(delta) + (1 - p_y) * math.log(delta * (c - 1) / (1 - delta))
            got = noisy_label_loss(z, y, delta, 0.0, 1.0, reduction="none")
            torch.testing.assert_close(got, closed, rtol=1e-10, atol=1e-12)


def test_delta_one_is_handled_clearly():
    z, y = t(Z_LAB), torch.tensor(Y_LAB)
    with pytest.raises(InputError, match="delta=1"):
        noisy_label_loss(z, y, 1.0, 1.0, 1.0)
    # α2 = 0: L_n is plain cross entropy
    assert noisy_label_loss(z, y, 1.0, 1.0, 0.0).item() == pytest.approx(cross_entropy(z, y).item())
    with pytest.raises(InputError):
        noisy_label_loss(z, y, 0.0, 1.0, 1.0)


def test_baselines_hand_values():
    z, y = t(Z_LAB), torch.tensor(Y_LAB)
    p = np_softmax(Z_LAB)
    p_y = p[np.arange(2), Y_LAB]
    ce = -np.log(p_y)
    assert cross_entropy(z, y).item() == pytest.approx(ce.mean())
    # SCE: α CE + β RCE with the reference code's clamp of the one-hot label to [1e-4, 1]:
    # RCE = −Σ p ln clamp(q) = −ln(1e-4)·(1 − p_y), i.e. A = ln 1e-4 = −9.21.
    q = np.clip(np.eye(3)[Y_LAB], 1e-4, 1.0)
    rce_ref = -(p * np.log(q)).sum(1)
    assert rce_ref == pytest.approx(-math.log(1e-4) * (1 - p_y))
    assert symmetric_cross_entropy(z, y).item() == pytest.approx(np.mean(0.1 * ce + rce_ref))
    # The text's A = −4 stays available.
    assert symmetric_cross_entropy(z, y, log_clamp=-4.0).item() == pytest.approx(np.mean(0.1 * ce + 4 * (1 - p_y)))
    assert generalized_cross_entropy(z, y).item() == pytest.approx(np.mean((1 - p_y ** 0.7) / 0.7))
    # label smoothing with δ equals torch's label_smoothing ε where δ = 1 − ε + ε/C
    eps = 0.3
    ref = torch.nn.functional.cross_entropy(z, y, label_smoothing=eps)
    assert label_smoothing_cross_entropy(z, y, delta=1 - eps + eps / 3).item() == pytest.approx(ref.item())
    # L_p / FixMatch: hard pseudo-label CE on confident rows, mean over all unlabeled rows
    pu = np_softmax(Z_UNL)
    m = pu.max(1) > 0.95
    lp = (m * -np.log(pu.max(1))).sum() / 3
    assert hard_pseudo_label_loss(t(Z_UNL)).item() == pytest.approx(lp)
    # ξ = 1 with the hard target is exactly L_p
    hard = missing_label_loss(z, y, t(Z_UNL), gamma=0.95, xi=1.0, lambda1=0.0, target="hard")
    assert hard.item() == pytest.approx(lp)


def test_registry_values_and_missing_label_semantics():
    z = t(np.concatenate([Z_LAB, Z_UNL]))
    y = torch.tensor([0, 2, -1, -1, -1])
    assert set(LOSSES) >= {"baseline", "robust", "robust-paper", "robust-hard", "robust-teacher", "fixmatch", "sce",
                           "gce", "ls"}
    ce = cross_entropy(t(Z_LAB), torch.tensor(Y_LAB)).item()
    assert LOSSES["baseline"](z, y).item() == pytest.approx(ce)
    for name, target in (("robust-paper", "paper"), ("robust-hard", "hard"), ("robust", "hard")):
        ref = missing_label_loss(t(Z_LAB), torch.tensor(Y_LAB), t(Z_UNL), 0.6, 0.8, 0.7, 0.4, target=target).item()
        got = LOSSES[name](z, y, gamma=0.6, xi=0.8, lambda1=0.7, lambda2=0.4).item()
        assert got == pytest.approx(ref), name
    ref_n = 0.7 * noisy_label_loss(t(Z_LAB), torch.tensor(Y_LAB), 0.8).item() + 0.4 * missing_label_loss(
        t(Z_LAB), torch.tensor(Y_LAB), t(Z_UNL), 0.6, 0.8, 0.0, 1.0, target="paper").item()
    got_n = LOSSES["robust-paper"](z, y, gamma=0.6, xi=0.8, lambda1=0.7, lambda2=0.4, delta=0.8).item()
    assert got_n == pytest.approx(ref_n)
    lp = hard_pseudo_label_loss(t(Z_UNL)).item()
    assert LOSSES["fixmatch"](z, y).item() == pytest.approx(ce + lp)
    assert LOSSES["sce"](z, y).item() == pytest.approx(symmetric_cross_entropy(t(Z_LAB), torch.tensor(Y_LAB)).item())
    assert LOSSES["gce"](z, y).item() == pytest.approx(generalized_cross_entropy(t(Z_LAB), torch.tensor(Y_LAB)).item())
    assert LOSSES["ls"](z, y).item() == pytest.approx(
        label_smoothing_cross_entropy(t(Z_LAB), torch.tensor(Y_LAB)).item())
    with pytest.raises(InputError):
        LOSSES["baseline"](z, torch.tensor([0, 3, -1, -1, -1]))
    with pytest.raises(InputError):
        LOSSES["baseline"](z, torch.tensor([0, 2, -2, -1, -1]))


@pytest.mark.parametrize("name", ["baseline", "robust", "fixmatch", "sce", "gce", "ls"])
def test_reductions(name):
    g = torch.Generator().manual_seed(3)
    z = torch.randn(9, 4, generator=g, dtype=torch.float64) * 3
    y = torch.tensor([0, 1, -1, 3, -1, 2, 2, -1, 0])
    f = LOSSES[name]
    kw = {"gamma": 0.5} if name in ("robust", "fixmatch") else {}
    mean = f(z, y, **kw)
    total = f(z, y, reduction="sum", **kw)
    per = f(z, y, reduction="none", **kw)
    assert per.shape == (9,)
    assert per.sum().item() == pytest.approx(total.item())
    if name not in ("robust", "fixmatch"):  # one term: mean = sum / #labeled
        assert mean.item() == pytest.approx(total.item() / 6)
        assert torch.all(per[y < 0] == 0)
    with pytest.raises(InputError):
        f(z, y, reduction="avg", **kw)


def test_missing_label_loss_reduction_none_layout():
    per = missing_label_loss(t(Z_LAB), torch.tensor(Y_LAB), t(Z_UNL), 0.6, 0.8, 0.7, 0.4, reduction="none")
    assert per.shape == (5,)
    mean = missing_label_loss(t(Z_LAB), torch.tensor(Y_LAB), t(Z_UNL), 0.6, 0.8, 0.7, 0.4)
    assert (per[:2].sum() / 2 + per[2:].sum() / 3).item() == pytest.approx(mean.item())
    assert per[3].item() == 0.0  # the unconfident unlabeled row


def test_resolve_loss_names_every_parameter():
    r = resolve_loss("robust")
    assert r.name == DEFAULT_ROBUST and r.requested == "robust" and r.target == ROBUST_VARIANTS[DEFAULT_ROBUST]
    rec = r.as_dict()
    for k in ("loss", "target", "gamma", "xi", "lambda1", "lambda2", "delta", "alpha1", "alpha2"):
        assert k in rec
    assert rec["gamma"] == 0.95 and rec["delta"] is None
    assert rec["xi"] == (0.99 if r.name == "robust-hard" else 0.9)  # the hard target's ξ sits above γ
    assert resolve_loss("robust-paper").as_dict()["xi"] == 0.9
    # target=... picks the variant by name; a contradicting target on a named variant is refused.
    assert resolve_loss("robust", {"target": "paper", "gamma": "0.9"}).name == "robust-paper"
    assert resolve_loss("robust", {"target": "paper", "gamma": 0.9}).as_dict()["gamma"] == 0.9
    with pytest.raises(InputError, match="fixes target"):
        resolve_loss("robust-hard", {"target": "teacher"})
    with pytest.raises(InputError, match="no parameter 'q'"):
        resolve_loss("robust-hard", {"q": 0.7})
    with pytest.raises(InputError, match="noisy_delta"):
        resolve_loss("sce", noisy_delta=0.9)
    n = resolve_loss("robust-teacher", noisy_delta=0.8)
    assert n.as_dict()["delta"] == 0.8 and "delta 0.8" in n.label()
    s = resolve_loss("sce").as_dict()
    assert s["target"] is None and s["params"]["log_clamp"] == pytest.approx(math.log(1e-4))
