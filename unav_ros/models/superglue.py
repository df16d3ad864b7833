"""
SuperGlue (Sarlin et al., CVPR 2020), written from the published architecture.

``SuperGlueNet`` keeps the official module names (``kenc``, ``gnn``,
``final_proj``, ``bin_score``), so ``superglue_indoor.pth`` and
``superglue_outdoor.pth`` load with ``strict=True``. It returns the
log-assignment matrix with dustbins (log-space Sinkhorn); ``extract_matches``
turns it into mutual matches above a threshold, as the reference does.
"""

from copy import deepcopy
from typing import List, Tuple

import numpy as np
import torch
from torch import nn

from unav_ros.models.base import Features, Matcher, Matches, ModelError
from unav_ros.models.runtime import RUNTIME_CONF, wrap_runtime
from unav_ros.models.torch_setup import configure_threads, resolve_device
from unav_ros.models.weights import load_state_strict, load_torch_state, require_file


def mlp(channels: List[int], do_bn: bool = True) -> nn.Sequential:
    """1x1-conv perceptron: Conv1d (+ BatchNorm1d + ReLU between layers)."""
    layers: List[nn.Module] = []
    for i in range(1, len(channels)):
        layers.append(nn.Conv1d(channels[i - 1], channels[i], kernel_size=1, bias=True))
        if i < len(channels) - 1:
            if do_bn:
                layers.append(nn.BatchNorm1d(channels[i]))
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def normalize_keypoints(kpts: torch.Tensor, size_wh: torch.Tensor) -> torch.Tensor:
    """Centre (B, N, 2) pixel keypoints on the image and scale by 0.7 * its larger side."""
    size = size_wh.to(kpts)
    center = size / 2
    scaling = size.max(1, keepdim=True).values * 0.7
    return (kpts - center[:, None, :]) / scaling[:, None, :]


class KeypointEncoder(nn.Module):
    """Encode (x, y, score) with an MLP into the descriptor space."""

    def __init__(self, feature_dim: int, layers: List[int]) -> None:
        super().__init__()
        self.encoder = mlp([3] + list(layers) + [feature_dim])
        nn.init.constant_(self.encoder[-1].bias, 0.0)

    def forward(self, kpts: torch.Tensor, scores: torch.Tensor) -> torch.Tensor:
        """Return (B, D, N) positional encodings."""
        return self.encoder(torch.cat([kpts.transpose(1, 2), scores.unsqueeze(1)], dim=1))


def attention(query, key, value):
    """Scaled dot-product attention over (B, d, heads, N) tensors."""
    dim = query.shape[1]
    scores = torch.einsum('bdhn,bdhm->bhnm', query, key) / dim ** 0.5
    prob = torch.nn.functional.softmax(scores, dim=-1)
    return torch.einsum('bhnm,bdhm->bdhn', prob, value), prob


class MultiHeadedAttention(nn.Module):
    """Multi-head attention with 1x1-conv projections (4 heads in SuperGlue)."""

    def __init__(self, num_heads: int, d_model: int) -> None:
        super().__init__()
        assert d_model % num_heads == 0
        self.dim = d_model // num_heads
        self.num_heads = num_heads
        self.merge = nn.Conv1d(d_model, d_model, kernel_size=1)
        self.proj = nn.ModuleList([deepcopy(self.merge) for _ in range(3)])

    def forward(self, query, key, value):
        """Attend from query to key/value, all (B, D, N)."""
        b = query.size(0)
        query, key, value = [layer(x).view(b, self.dim, self.num_heads, -1)
                             for layer, x in zip(self.proj, (query, key, value))]
        x, _ = attention(query, key, value)
        return self.merge(x.contiguous().view(b, self.dim * self.num_heads, -1))


class AttentionalPropagation(nn.Module):
    """One message-passing update: attention message, then MLP on [x, message]."""

    def __init__(self, feature_dim: int, num_heads: int) -> None:
        super().__init__()
        self.attn = MultiHeadedAttention(num_heads, feature_dim)
        self.mlp = mlp([feature_dim * 2, feature_dim * 2, feature_dim])
        nn.init.constant_(self.mlp[-1].bias, 0.0)

    def forward(self, x, source):
        """Return the residual update of x given the source set."""
        message = self.attn(x, source, source)
        return self.mlp(torch.cat([x, message], dim=1))


class AttentionalGNN(nn.Module):
    """Alternating self- and cross-attention layers."""

    def __init__(self, feature_dim: int, layer_names: List[str]) -> None:
        super().__init__()
        self.layers = nn.ModuleList([AttentionalPropagation(feature_dim, 4)
                                     for _ in range(len(layer_names))])
        self.names = list(layer_names)

    def forward(self, desc0, desc1):
        """Update both descriptor sets through all layers."""
        for layer, name in zip(self.layers, self.names):
            src0, src1 = (desc1, desc0) if name == 'cross' else (desc0, desc1)
            delta0, delta1 = layer(desc0, src0), layer(desc1, src1)
            desc0, desc1 = desc0 + delta0, desc1 + delta1
        return desc0, desc1


def log_sinkhorn_iterations(z, log_mu, log_nu, iters: int):
    """Sinkhorn normalisation in log space: rows to log_mu, columns to log_nu."""
    u, v = torch.zeros_like(log_mu), torch.zeros_like(log_nu)
    for _ in range(iters):
        u = log_mu - torch.logsumexp(z + v.unsqueeze(1), dim=2)
        v = log_nu - torch.logsumexp(z + u.unsqueeze(2), dim=1)
    return z + u.unsqueeze(2) + v.unsqueeze(1)


def log_optimal_transport(scores, alpha, iters: int):
    """
    Add a dustbin row and column of score ``alpha`` and solve the optimal transport.

    Marginals: each real point has mass 1, the dustbin of image 0 has mass n
    and that of image 1 mass m (normalised by m + n inside, multiplied back on
    return, so exp() of the result is a transport plan with those marginals).
    """
    b, m, n = scores.shape
    one = scores.new_tensor(1)
    ms, ns = (m * one).to(scores), (n * one).to(scores)
    bins0 = alpha.expand(b, m, 1)
    bins1 = alpha.expand(b, 1, n)
    alpha = alpha.expand(b, 1, 1)
    couplings = torch.cat([torch.cat([scores, bins0], -1), torch.cat([bins1, alpha], -1)], 1)
    norm = -(ms + ns).log()
    log_mu = torch.cat([norm.expand(m), ns.log()[None] + norm])
    log_nu = torch.cat([norm.expand(n), ms.log()[None] + norm])
    log_mu, log_nu = log_mu[None].expand(b, -1), log_nu[None].expand(b, -1)
    z = log_sinkhorn_iterations(couplings, log_mu, log_nu, iters)
    return z - norm


def extract_matches(log_assignment: torch.Tensor, threshold: float) -> Tuple[torch.Tensor, ...]:
    """
    Return (matches0, matches1, mscores0, mscores1) from a (B, M+1, N+1) log-assignment.

    A pair is kept when each is the other's best (excluding dustbins) and
    exp(score) exceeds ``threshold``; unmatched entries are -1 (score 0).
    """
    scores = log_assignment[:, :-1, :-1]
    max0, max1 = scores.max(2), scores.max(1)
    indices0, indices1 = max0.indices, max1.indices
    arange0 = torch.arange(indices0.shape[1], device=scores.device)[None]
    arange1 = torch.arange(indices1.shape[1], device=scores.device)[None]
    mutual0 = arange0 == indices1.gather(1, indices0)
    mutual1 = arange1 == indices0.gather(1, indices1)
    zero = scores.new_tensor(0)
    mscores0 = torch.where(mutual0, max0.values.exp(), zero)
    mscores1 = torch.where(mutual1, mscores0.gather(1, indices1), zero)
    valid0 = mutual0 & (mscores0 > threshold)
    valid1 = mutual1 & valid0.gather(1, indices1)
    indices0 = torch.where(valid0, indices0, indices0.new_tensor(-1))
    indices1 = torch.where(valid1, indices1, indices1.new_tensor(-1))
    return indices0, indices1, mscores0, mscores1


class SuperGlueNet(nn.Module):
    """Keypoint encoder + attentional GNN + final projection + optimal transport."""

    def __init__(self, descriptor_dim: int = 256,
                 keypoint_encoder: Tuple[int, ...] = (32, 64, 128, 256),
                 gnn_layers: Tuple[str, ...] = ('self', 'cross') * 9,
                 sinkhorn_iterations: int = 100) -> None:
        super().__init__()
        self.descriptor_dim = descriptor_dim
        self.sinkhorn_iterations = sinkhorn_iterations
        self.kenc = KeypointEncoder(descriptor_dim, list(keypoint_encoder))
        self.gnn = AttentionalGNN(descriptor_dim, list(gnn_layers))
        self.final_proj = nn.Conv1d(descriptor_dim, descriptor_dim, kernel_size=1, bias=True)
        self.register_parameter('bin_score', nn.Parameter(torch.tensor(1.)))

    def forward(self, kpts0, scores0, desc0, size0, kpts1, scores1, desc1, size1):
        """Return the (B, M+1, N+1) log-assignment; desc (B, D, N), kpts (B, N, 2), size (B, 2)."""
        desc0 = desc0 + self.kenc(normalize_keypoints(kpts0, size0), scores0)
        desc1 = desc1 + self.kenc(normalize_keypoints(kpts1, size1), scores1)
        desc0, desc1 = self.gnn(desc0, desc1)
        mdesc0, mdesc1 = self.final_proj(desc0), self.final_proj(desc1)
        scores = torch.einsum('bdn,bdm->bnm', mdesc0, mdesc1) / self.descriptor_dim ** 0.5
        return log_optimal_transport(scores, self.bin_score, self.sinkhorn_iterations)


def example_inputs_superglue(dim: int, device) -> Tuple[torch.Tensor, ...]:
    """Return example inputs (two sets of 20 and 30 points) for the ONNX export."""
    def side(n: int) -> Tuple[torch.Tensor, ...]:
        return (torch.rand(1, n, 2, device=device) * 100, torch.rand(1, n, device=device),
                torch.nn.functional.normalize(torch.randn(1, dim, n, device=device), dim=1),
                torch.tensor([[640.0, 480.0]], device=device))
    return side(20) + side(30)


class SuperGlueMatcher(Matcher):
    """SuperGlue for SuperPoint features; ``conf['weights']``: superglue_indoor/outdoor.pth."""

    name = 'superglue'
    features = 'superpoint'
    default_conf = {
        'weights': None,
        'descriptor_dim': 256,
        'keypoint_encoder': [32, 64, 128, 256],
        'gnn_layers': ['self', 'cross'] * 9,
        'sinkhorn_iterations': 100,
        'match_threshold': 0.2,
        'device': 'cpu',
        'num_threads': None,
        **RUNTIME_CONF,
    }

    def _init(self) -> None:
        configure_threads(self.conf['num_threads'])
        self.device = resolve_device(self.conf['device'])
        self.weights_path = require_file(
            self.conf['weights'], 'SuperGlue (superglue_indoor.pth / superglue_outdoor.pth)')
        net = SuperGlueNet(int(self.conf['descriptor_dim']), tuple(self.conf['keypoint_encoder']),
                           tuple(self.conf['gnn_layers']), int(self.conf['sinkhorn_iterations']))
        load_state_strict(net, load_torch_state(self.weights_path), self.weights_path, 'SuperGlue')
        net = net.eval().to(self.device)
        keys = ('keypoints', 'scores', 'descriptors', 'image_size')
        sides = [f'{k}{i}' for i in (0, 1) for k in keys]
        dynamic = {f'keypoints{i}': {1: f'n{i}'} for i in (0, 1)}
        dynamic.update({f'scores{i}': {1: f'n{i}'} for i in (0, 1)})
        dynamic.update({f'descriptors{i}': {2: f'n{i}'} for i in (0, 1)})
        dynamic['log_assignment'] = {1: 'n0_plus_1', 2: 'n1_plus_1'}
        self.net = wrap_runtime(net, self.conf, 'superglue', example_inputs_superglue(
            int(self.conf['descriptor_dim']), self.device), sides, ['log_assignment'], dynamic)

    def match(self, features0: Features, features1: Features) -> Matches:
        """Match two SuperPoint feature sets."""
        dim = self.conf['descriptor_dim']
        for f in (features0, features1):
            if f.descriptors.shape[1] != dim:
                raise ModelError(f'superglue expects {dim}-D (SuperPoint) descriptors, '
                                 f'got {f.descriptors.shape[1]}-D')
        if len(features0) == 0 or len(features1) == 0:
            return Matches(np.zeros((0, 2), np.int64), np.zeros(0, np.float32))

        def tensors(f: Features):
            return (torch.from_numpy(f.keypoints)[None].to(self.device),
                    torch.from_numpy(f.scores)[None].to(self.device),
                    torch.from_numpy(f.descriptors.T.copy())[None].to(self.device),
                    torch.tensor([f.image_size], dtype=torch.float32, device=self.device))
        with torch.inference_mode():
            z = self.net(*tensors(features0), *tensors(features1))
            m0, _, s0, _ = extract_matches(z, float(self.conf['match_threshold']))
        m0, s0 = m0[0].cpu().numpy(), s0[0].cpu().numpy()
        valid = np.nonzero(m0 >= 0)[0]
        return Matches(np.stack([valid, m0[valid]], axis=1), s0[valid])
