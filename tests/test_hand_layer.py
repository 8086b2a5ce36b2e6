"""The torch layer: shapes, dtypes, agreement with the numpy FK, gradients."""

from __future__ import annotations

import numpy as np
import torch

from graspforge.hand import HandLayer, forward_kinematics, load_hand

HAND = load_hand()


def _inputs(n: int, dtype=torch.float64, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    t = torch.rand(n, 3, generator=g, dtype=dtype) * 0.2
    q = torch.randn(n, 4, generator=g, dtype=dtype)
    lo, hi = torch.tensor(HAND.lower, dtype=dtype), torch.tensor(HAND.upper, dtype=dtype)
    theta = lo + (hi - lo) * torch.rand(n, HAND.n_joints, generator=g, dtype=dtype)
    return t, q, theta


def test_shapes_and_float32_batch() -> None:
    layer = HandLayer(HAND).to(torch.float32)
    t, q, theta = _inputs(1024, torch.float32)
    verts, normals, rot, pos = layer.vertices(t, q, theta)
    v = layer.local_vertices.shape[0]
    assert verts.shape == normals.shape == (1024, v, 3) and verts.dtype == torch.float32
    assert rot.shape == (1024, 16, 3, 3) and pos.shape == (1024, 16, 3)
    assert layer.frames(rot, pos).shape == (1024, 16, 4, 4)
    assert int(layer.faces.max()) < v
    torch.testing.assert_close(normals.norm(dim=-1), torch.ones(1024, v), atol=1e-4, rtol=0)
    for name in HAND.grasp_type_names:
        idx = layer.contact_index(name)
        assert len(idx) > 0
        links = {HAND.link_names[i] for i in layer.vertex_link[idx].tolist()}
        assert links == set(HAND.contact_links(name))


def test_vertices_follow_the_numpy_kinematics() -> None:
    layer = HandLayer(HAND)
    t, q, theta = _inputs(4)
    verts, _, _, _ = layer.vertices(t, q, theta)
    coupled = HAND.couple(theta.numpy())
    frames = forward_kinematics(HAND, t.numpy(), q.numpy(), coupled)
    link = layer.vertex_link.numpy()
    local = layer.local_vertices.numpy()
    per_vertex = frames[:, link]  # (B, V, 4, 4)
    expected = np.einsum("bvij,vj->bvi", per_vertex[..., :3, :3], local) + per_vertex[..., :3, 3]
    np.testing.assert_allclose(verts.numpy(), expected, atol=1e-10)


def test_gradcheck() -> None:
    layer = HandLayer(HAND, resolution=4, spacing=0.05)
    t, q, theta = _inputs(2)
    inputs = tuple(x.clone().requires_grad_(True) for x in (t, q, theta))
    assert torch.autograd.gradcheck(lambda a, b, c: layer.vertices(a, b, c)[:2], inputs, eps=1e-6, atol=1e-5,
                                    fast_mode=True)
