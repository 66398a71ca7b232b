"""Gradients of the losses: the confidence-penalty direction of the "paper" variant, finiteness for
extreme logits, masked rows contributing nothing, and the EMA teacher."""

import pytest
import torch

from simgrasp.losses import LOSSES, EMATeacher, missing_label_loss, noisy_label_loss, unlabeled_loss

torch.set_num_threads(1)

NAMES = ["baseline", "robust", "robust-paper", "robust-teacher", "fixmatch", "sce", "gce", "ls"]


def test_paper_variant_gradient_is_the_confidence_penalty():
    g = torch.Generator().manual_seed(0)
    c, n, xi, lam2, gamma = 5, 8, 0.7, 0.6, 0.6
    z = (torch.randn(n, c, generator=g, dtype=torch.float64) * 2).requires_grad_()
    z_lab = torch.randn(2, c, generator=g, dtype=torch.float64)
    loss = missing_label_loss(z_lab, torch.tensor([0, 1]), z, gamma, xi, 1.0, lam2, target="paper")
    (grad,) = torch.autograd.grad(loss, z)
    p = torch.softmax(z.detach(), 1)
    mask = (p.max(1).values > gamma).to(p.dtype)
    assert 0 < mask.sum() < n  # both kinds of rows present
    a = (c * xi - 1) / (c - 1)
    expected = lam2 / n * mask[:, None] * (1 - a) * (p - 1 / c)  # docs/design.md §8
    torch.testing.assert_close(grad, expected, rtol=1e-10, atol=1e-14)


def test_paper_variant_descends_toward_uniform_hard_variant_sharpens():
    z0 = torch.tensor([[3.0, 1.0, 0.0, -1.0]], dtype=torch.float64)

    def entropy_after_step(target):
        z = z0.clone().requires_grad_()
        loss, _ = unlabeled_loss(z, gamma=0.0, xi=0.95, target=target)
        (grad,) = torch.autograd.grad(loss, z)
        p = torch.softmax(z0 - 0.5 * grad, 1)
        return -(p * p.log()).sum().item()

    p0 = torch.softmax(z0, 1)
    h0 = -(p0 * p0.log()).sum().item()
    assert entropy_after_step("paper") > h0  # confidence penalty: flatter prediction
    assert entropy_after_step("hard") < h0  # a smoothed hard pseudo-label sharpens (ξ = 0.95 > p_max = 0.83)


@pytest.mark.parametrize("name", NAMES)
def test_extreme_logits_give_finite_values_and_gradients(name):
    z = torch.tensor([[1e4, -1e4, 0.0], [-1e4, 1e4, -1e4], [1e4, 1e4, -1e4], [-1e4, -1e4, 1e4],
                      [1e4, -1e4, 1e4]], dtype=torch.float32, requires_grad=True)
    y = torch.tensor([1, 1, 2, -1, -1])  # wrong-and-certain, right-and-certain, missing
    kw = {"gamma": 0.5} if name.startswith("robust") or name == "fixmatch" else {}
    if name == "robust-teacher":
        kw["teacher_logits"] = -z.detach()
    for extra in ({}, {"delta": 0.9}) if name.startswith("robust") else ({},):
        loss = LOSSES[name](z, y, **kw, **extra)
        (grad,) = torch.autograd.grad(loss, z)
        assert torch.isfinite(loss) and torch.isfinite(grad).all(), (name, extra, loss, grad)


@pytest.mark.parametrize("target", ["paper", "hard", "teacher"])
def test_missing_label_loss_extreme_logits(target):
    z_l = torch.tensor([[1e4, -1e4], [-1e4, 1e4]], requires_grad=True)
    z_u = torch.tensor([[1e4, -1e4], [0.0, 0.0]], requires_grad=True)
    loss = missing_label_loss(z_l, torch.tensor([1, 1]), z_u, 0.5, 0.9, target=target,
                              teacher_logits=-z_u.detach())
    gl, gu = torch.autograd.grad(loss, (z_l, z_u))
    assert torch.isfinite(loss) and torch.isfinite(gl).all() and torch.isfinite(gu).all()
    nl = noisy_label_loss(z_l, torch.tensor([1, 0]), delta=0.99)
    assert torch.isfinite(nl) and torch.isfinite(torch.autograd.grad(nl, z_l)[0]).all()


@pytest.mark.parametrize("name", NAMES)
def test_masked_rows_contribute_nothing(name):
    g = torch.Generator().manual_seed(5)
    z = torch.randn(10, 4, generator=g) * 3
    z[2] = torch.tensor([9.0, 0, 0, 0])  # a confident unlabeled row that would count if unmasked
    y = torch.tensor([0, 1, -1, 3, -1, 2, 2, -1, 0, 1])
    mask = torch.tensor([True, True, False, True, True, False, True, True, False, True])
    kw = {"gamma": 0.5} if name.startswith("robust") or name == "fixmatch" else {}
    if name == "robust-teacher":
        kw["teacher_logits"] = z.flip(1) * 2  # rows aligned with the logits; masked rows never read

    def run(z_in, y_in):
        z_in = z_in.clone().requires_grad_()
        loss = LOSSES[name](z_in, y_in, mask=mask, **kw)
        return loss.detach(), torch.autograd.grad(loss, z_in)[0]

    l0, g0 = run(z, y)
    z2, y2 = z.clone(), y.clone()
    z2[~mask] = torch.randn(int((~mask).sum()), 4, generator=g) * 50
    y2[~mask] = torch.tensor([3, -1, 1])
    l1, g1 = run(z2, y2)
    assert l0.item() == pytest.approx(l1.item(), rel=1e-6)
    torch.testing.assert_close(g0[mask], g1[mask])
    assert torch.all(g0[~mask] == 0) and torch.all(g1[~mask] == 0)
    # a mask of all-False gives 0, not NaN
    l_empty = LOSSES[name](z, y, mask=torch.zeros(10, dtype=torch.bool), **kw)
    assert l_empty.item() == 0.0


def test_missing_label_loss_masks():
    g = torch.Generator().manual_seed(6)
    z_l, z_u = torch.randn(4, 3, generator=g), torch.randn(5, 3, generator=g) * 4
    y = torch.tensor([0, 1, 2, 0])
    lm = torch.tensor([True, False, True, True])
    um = torch.tensor([True, True, False, True, False])
    ref = missing_label_loss(z_l[lm], y[lm], z_u[um], 0.4, 0.8, 0.5, 2.0)
    got = missing_label_loss(z_l, y, z_u, 0.4, 0.8, 0.5, 2.0, labeled_mask=lm, unlabeled_mask=um)
    assert got.item() == pytest.approx(ref.item(), rel=1e-6)


def test_ema_teacher_update():
    student = torch.nn.Sequential(torch.nn.Linear(3, 2), torch.nn.BatchNorm1d(2))
    teacher = EMATeacher(student)
    assert all(not p.requires_grad for p in teacher.parameters())
    w0 = teacher.module[0].weight.clone()
    with torch.no_grad():
        student[0].weight.add_(1.0)
        student[1].running_mean.fill_(3.0)
    teacher.update(student, decay=0.9)
    torch.testing.assert_close(teacher.module[0].weight, 0.9 * w0 + 0.1 * student[0].weight)
    assert torch.all(teacher.module[1].running_mean == 3.0)
    out = teacher(torch.randn(4, 3))
    assert out.shape == (4, 2) and not out.requires_grad
    teacher.train()
    assert not teacher.module.training


@pytest.mark.parametrize("name", NAMES)
def test_nan_in_an_excluded_row_never_reaches_the_gradient(name):
    """reduce() zeroes excluded rows' losses; the losses also zero excluded rows' logits first, since an
    overflowed row (inf / NaN logits) would otherwise come back through the chain rule (0 * NaN) into
    every shared weight."""
    g = torch.Generator().manual_seed(2)
    w = (torch.randn(5, 4, generator=g) * 100).requires_grad_()
    x = torch.randn(6, 5, generator=g)
    x[2] = 1e38  # a padded row: its logits overflow to +-inf and NaN (inf - inf) in float32
    y = torch.tensor([0, 1, 2, -1, 3, -1])
    mask = torch.tensor([True, True, False, True, True, True])
    kw = {"gamma": 0.0} if name.startswith("robust") or name == "fixmatch" else {}
    if name == "robust-teacher":
        kw["teacher_logits"] = (x @ w).detach()
    assert not torch.isfinite(x @ w)[2].all()
    for extra in ({}, {"delta": 0.9}) if name.startswith("robust") else ({},):
        z = x @ w
        z.retain_grad()
        loss = LOSSES[name](z, y, mask=mask, **kw, **extra)
        loss.backward()
        assert torch.isfinite(loss) and torch.isfinite(w.grad).all(), (name, extra)
        assert torch.all(z.grad[2] == 0) and w.grad.abs().sum() > 0
        w.grad = None
