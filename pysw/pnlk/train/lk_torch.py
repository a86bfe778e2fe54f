"""A differentiable PointNetLK in torch, for training the feature network with the LK loss.

It runs the same inverse-compositional iteration as the numpy driver
(:class:`pnlk.registration.PointNetLK`, docs/registration.md), batched and with gradients:
both clouds are centred by their own means, J (K x 6) is the backward finite difference of the
template with step ``delta``, J+ = (J^T J)^-1 J^T, and each pass applies ``g <- exp(xi) g`` with
``xi = J+ (phi(g S) - phi_T)``. The gradient flows through J, J+ and every pass, as in Aoki et
al.'s training code. Twists are rotation first: xi = (omega, v).
"""

from __future__ import annotations

import torch

_SMALL = 1e-4


def hat(w: torch.Tensor) -> torch.Tensor:
    """Skew matrices (..., 3, 3) of vectors (..., 3)."""
    z = torch.zeros_like(w[..., 0])
    return torch.stack([
        torch.stack([z, -w[..., 2], w[..., 1]], dim=-1),
        torch.stack([w[..., 2], z, -w[..., 0]], dim=-1),
        torch.stack([-w[..., 1], w[..., 0], z], dim=-1),
    ], dim=-2)


def exp_se3(xi: torch.Tensor) -> torch.Tensor:
    """Rigid transforms (..., 4, 4) of twists xi = (omega, v), (..., 6); differentiable at 0."""
    w, v = xi[..., :3], xi[..., 3:]
    t2 = (w * w).sum(dim=-1)
    small = t2 < _SMALL * _SMALL
    t = torch.sqrt(torch.where(small, torch.ones_like(t2), t2))     # safe where small
    t4 = t2 * t2
    A = torch.where(small, 1.0 - t2 / 6.0 + t4 / 120.0, torch.sin(t) / t)
    half = torch.sin(t / 2.0) / (t / 2.0)
    B = torch.where(small, 0.5 - t2 / 24.0 + t4 / 720.0, 0.5 * half * half)
    C = torch.where(small, 1.0 / 6.0 - t2 / 120.0 + t4 / 5040.0, (t - torch.sin(t)) / (t * t * t))
    K = hat(w)
    K2 = K @ K
    eye = torch.eye(3, dtype=xi.dtype, device=xi.device).expand(K.shape)
    R = eye + A[..., None, None] * K + B[..., None, None] * K2
    V = eye + B[..., None, None] * K + C[..., None, None] * K2
    top = torch.cat([R, (V @ v[..., None])], dim=-1)                      # (..., 3, 4)
    bottom = torch.zeros(xi.shape[:-1] + (1, 4), dtype=xi.dtype, device=xi.device)
    bottom[..., 0, 3] = 1.0
    return torch.cat([top, bottom], dim=-2)


def transform(T: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
    """Points (B, N, 3) mapped by transforms (B, 4, 4): p R^T + t."""
    return p @ T[..., :3, :3].transpose(-1, -2) + T[..., None, :3, 3]


def translation(t: torch.Tensor) -> torch.Tensor:
    """Pure translations (B, 4, 4) by (B, 3)."""
    T = torch.eye(4, dtype=t.dtype, device=t.device).repeat(t.shape[0], 1, 1)
    T[:, :3, 3] = t
    return T


def invert_rigid(T: torch.Tensor) -> torch.Tensor:
    """Inverse of rigid transforms (B, 4, 4)."""
    Rt = T[..., :3, :3].transpose(-1, -2)
    out = torch.zeros_like(T)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -(Rt @ T[..., :3, 3:])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def pointnetlk(net, template: torch.Tensor, source: torch.Tensor, iterations: int = 5,
               delta: float = 1e-2, residual: bool = False, damping: float = 1e-6
               ) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Register ``source`` onto ``template`` with ``iterations`` LK passes (no early stop).

    ``net`` maps (B, N, 3) to global features (B, K). ``template``: (B, N, 3), ``source``:
    (B, M, 3). Returns ``(T_src_to_tmpl (B, 4, 4), r)``: with ``residual``, r (B, K) is
    phi(g S) - phi_T after the last update (one more extraction), else None. Like the numpy
    driver, it makes 1 + 6 + ``iterations`` extractions otherwise.
    """
    bsz, n = template.shape[0], template.shape[1]
    dtype, dev = template.dtype, template.device
    m_t = template.mean(dim=1)
    m_s = source.mean(dim=1)
    q_t = template - m_t[:, None]
    q_s = source - m_s[:, None]

    # phi_T and the six perturbed templates exp(-delta e_i) T in one batch (BatchNorm in eval
    # mode, so the batch composition does not change any feature).
    D = exp_se3(-delta * torch.eye(6, dtype=dtype, device=dev))                    # (6, 4, 4)
    pert = q_t[:, None] @ D[None, :, :3, :3].transpose(-1, -2) + D[None, :, None, :3, 3]
    feats = net(torch.cat([q_t[:, None], pert], dim=1).reshape(bsz * 7, n, 3)).reshape(bsz, 7, -1)
    phi_t = feats[:, 0]
    J = ((feats[:, 1:] - phi_t[:, None]) / delta).transpose(1, 2)                  # (B, K, 6)
    Jt = J.transpose(1, 2)
    H = Jt @ J
    # a tiny Tikhonov term keeps the solve defined while the features are still poor
    H = H + damping * H.diagonal(dim1=1, dim2=2).mean(dim=1)[:, None, None] * torch.eye(6, dtype=dtype, device=dev)
    pinv = torch.linalg.solve(H, Jt)                                               # (B, 6, K)

    g = torch.eye(4, dtype=dtype, device=dev).repeat(bsz, 1, 1)
    for _ in range(iterations):
        r = net(transform(g, q_s)) - phi_t
        xi = (pinv @ r[..., None])[..., 0]
        g = exp_se3(xi) @ g
    r = net(transform(g, q_s)) - phi_t if residual else None
    T = translation(m_t) @ g @ translation(-m_s)
    return T, r


LOSSES = ("squared", "norm")


def transform_loss(T_est: torch.Tensor, T_gt: torch.Tensor, kind: str = "squared") -> torch.Tensor:
    """Per-pair ||T_gt^-1 T_est - I||_F^2 (``squared``, PointNetLK's loss) or its square root
    (``norm``), (B,): 0 when the estimate is exact. The squared loss of a rotation error e is
    about 2 e^2, so a batch's loss is all in its few large errors; ``norm`` (about sqrt(2) e)
    weighs a 1 degree residual as much as a step of 1 degree towards a far pose."""
    E = invert_rigid(T_gt) @ T_est
    eye = torch.eye(4, dtype=E.dtype, device=E.device)
    sq = ((E - eye) ** 2).sum(dim=(1, 2))
    if kind == "squared":
        return sq
    if kind == "norm":
        return torch.sqrt(sq + 1e-12)          # finite gradient at an exact estimate
    raise ValueError(f"loss must be one of {LOSSES}, got {kind!r}")


def rotation_error_deg(T_est: torch.Tensor, T_gt: torch.Tensor) -> torch.Tensor:
    """Angle (degrees) of R_est R_gt^T per pair, (B,)."""
    R = T_est[:, :3, :3] @ T_gt[:, :3, :3].transpose(1, 2)
    c = ((R.diagonal(dim1=1, dim2=2).sum(dim=1) - 1.0) / 2.0).clamp(-1.0, 1.0)
    return torch.rad2deg(torch.arccos(c))
