"""Fast generation gives the copies of the plain loop it replaced, for the same seed (issue 19).

``plain_generate_windows`` is the generation loop as it was before finished windows were skipped
(every step runs every window, refinement and best-of-N out of place, the MoE blend out of place):
the fast :func:`generate_windows` must match it bitwise on one thread. A stored fingerprint,
computed by that code before the change, guards both against drifting together.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from poseaug_stream.augment.generate import (
    MIN_GEMM_ROWS, GenerationConfig, augment_motions, generate_windows, running_windows, velocity_bounds,
)
from poseaug_stream.augment.representation import LAYOUT, NUM_MODEL_JOINTS, FrameNormalizer, motion_to_frames
from poseaug_stream.augment.vae import MotionVAE, VAEConfig, load_vae
from poseaug_stream.body.rotations_torch import matrix_to_rot6d, rot6d_to_matrix

from .helpers import single_thread, swing_motion  # noqa: F401 (autouse fixture)

SHIPPED_PRIOR = Path(__file__).resolve().parents[2] / "models" / "motion_prior_bandai_ds2.pt"


# --- the plain loop, as it was (issue 19's baseline) -------------------------------------------

def _plain_orthonormalize(frames):
    out = frames.clone()
    out[..., LAYOUT.root_rot] = matrix_to_rot6d(rot6d_to_matrix(frames[..., LAYOUT.root_rot]))
    jr = frames[..., LAYOUT.joint_rot].unflatten(-1, (NUM_MODEL_JOINTS, 6))
    out[..., LAYOUT.joint_rot] = matrix_to_rot6d(rot6d_to_matrix(jr)).flatten(-2)
    return out


def _plain_clamp_points(pred, orig, bound):
    d = (pred - orig).unflatten(-1, (-1, 3))
    n = d.norm(dim=-1, keepdim=True)
    scale = torch.clamp(bound / n.clamp_min(1e-12), max=1.0)
    return orig + (d * scale).flatten(-2)


def _plain_refine(pred, orig, config):
    orig = orig.expand_as(pred)
    out = pred.clone()
    for part in (LAYOUT.root_pos, LAYOUT.joint_pos):
        out[..., part] = _plain_clamp_points(pred[..., part], orig[..., part], config.pos_bound_m)
    for part in (LAYOUT.root_vel, LAYOUT.joint_vel):
        lo, hi = velocity_bounds(orig[..., part], config.vel_ratio, config.vel_slack_mps)
        out[..., part] = torch.maximum(torch.minimum(pred[..., part], hi), lo)
    return _plain_orthonormalize(out)


def _plain_select(candidates, target):
    err = (candidates - target.unsqueeze(-2)).pow(2).mean(-1)
    return err.argmin(dim=-1)


def plain_generate_windows(model, windows, lengths, config, generator):
    """Every window at every step, in its given order (grad mode on: the MoE blend out of place)."""
    norm = model.normalizer
    bsz, w, d = windows.shape
    k, n = config.times, config.candidates
    with torch.enable_grad():
        orig_n = norm.normalize(windows)
        gen = torch.empty(bsz, k, w, d, dtype=windows.dtype)
        gen[:, :, 0] = orig_n[:, None, 0]
        for t in range(1, int(lengths.max())):
            x = orig_n[:, None, t].expand(bsz, k, d).reshape(-1, d)
            c = gen[:, :, t - 1].reshape(-1, d)
            mu, logvar = model.encode(x, c)
            mu = mu.unsqueeze(1).expand(-1, n, -1).reshape(-1, mu.shape[-1])
            logvar = logvar.unsqueeze(1).expand(-1, n, -1).reshape(-1, logvar.shape[-1])
            if config.latent_scale != 1.0:
                logvar = logvar + 2.0 * math.log(max(config.latent_scale, 1e-12))
            c_n = c.unsqueeze(1).expand(-1, n, d).reshape(-1, d)
            eps = torch.randn(mu.shape, generator=generator, dtype=mu.dtype, device=mu.device)
            y = model.decode(mu + eps * torch.exp(0.5 * logvar), c_n)
            y_raw = _plain_refine(norm.denormalize(y).view(bsz, k, n, d), windows[:, None, None, t], config)
            y_n = norm.normalize(y_raw)
            if config.select_on == "frame":
                idx = _plain_select(y_n, orig_n[:, None, t])
            else:
                idx = _plain_select(y_raw[..., LAYOUT.joint_rot], windows[:, None, t, LAYOUT.joint_rot])
            gen[:, :, t] = torch.gather(y_n, 2, idx[..., None, None].expand(bsz, k, 1, d)).squeeze(2).detach()
        return norm.denormalize(gen).detach()


# --- fixtures ----------------------------------------------------------------------------------

def _frames(n_clips: int = 3, length: int = 40) -> list[torch.Tensor]:
    return [motion_to_frames(swing_motion(length, s), torch.float32) for s in range(n_clips)]


def _tiny_model(frames) -> MotionVAE:
    torch.manual_seed(0)
    config = VAEConfig(latent_size=8, num_experts=3, gate_hidden=16)
    return MotionVAE(config, normalizer=FrameNormalizer.fit(frames)).eval()


LENGTHS = [40, 17, 33, 40, 6, 25]
# 12 windows: with 3 copies the running set shrinks from 12 to the floor of 6 through odd counts
LENGTHS_12 = [40, 17, 33, 40, 6, 25, 38, 12, 29, 21, 35, 9]


def _windows(frames, count: int) -> torch.Tensor:
    return torch.stack([frames[i % len(frames)] for i in range(count)])


def _assert_same_valid_frames(fast, plain, lengths):
    for r, length in enumerate(lengths):
        assert torch.equal(fast[r, :, :length], plain[r, :, :length]), f"window {r} differs"


# --- tests -------------------------------------------------------------------------------------

def test_running_windows_longest_first_with_a_floor():
    order, rows = running_windows([40, 17, 33, 40, 6, 25], times=4)
    assert order == [0, 3, 2, 5, 1, 4]  # longest first, ties in their given order
    assert len(rows) == 40
    # at t = 30 windows 0, 3, 2 run: 3 x 4 = 12 encoder rows < 16, so 4 windows are computed
    assert rows[30] == 4 and rows[0] == 6 and rows[39] == 4
    assert all(r * 4 >= MIN_GEMM_ROWS for r in rows)
    # an odd row count is made even: 7 running windows x 3 copies = 21 rows -> 8 windows
    order3, rows3 = running_windows([9, 9, 9, 9, 9, 9, 9, 2, 2, 2], times=3)
    assert order3 == list(range(10)) and rows3 == [10, 10] + [8] * 7


def test_running_windows_keeps_the_whole_batch_when_it_cannot_shrink():
    # 3 windows x 5 copies = 15 rows: below the GEMM floor, every step runs everything in order
    assert running_windows([10, 3, 7], times=5) == ([0, 1, 2], [3] * 10)
    # 7 windows x 3 copies = 21 rows, odd: the tail of element-wise kernels would move
    assert running_windows([5, 1, 1, 1, 1, 1, 1], times=3) == (list(range(7)), [7] * 5)
    assert running_windows([], times=4) == ([], [])


@pytest.mark.parametrize("times,candidates,latent_scale,select_on,count", [
    (3, 2, 1.5, "frame", 12),      # shrinking through odd row counts
    (3, 2, 1.5, "frame", 7),       # 21 rows, odd: never shrinks
    (4, 2, 1.0, "frame", 12),      # paper's sampling
    (4, 1, 4.0, "rotations", 12),  # one candidate, rotation criterion
    (2, 3, 1.5, "frame", 12),      # odd candidates
    (1, 2, 1.5, "frame", 12),      # 12 rows: never shrinks
])
def test_fast_generation_equals_the_plain_loop_bitwise(times, candidates, latent_scale, select_on, count):
    frames = _frames()
    model = _tiny_model(frames)
    lens = LENGTHS_12[:count]
    win, lengths = _windows(frames, count), torch.tensor(lens)
    cfg = GenerationConfig(times=times, candidates=candidates, latent_scale=latent_scale, select_on=select_on)
    fast = generate_windows(model, win, lengths, cfg, torch.Generator().manual_seed(3))
    plain = plain_generate_windows(model, win, lengths, cfg, torch.Generator().manual_seed(3))
    _assert_same_valid_frames(fast, plain, lens)


def test_frames_past_a_window_repeat_its_last_frame():
    frames = _frames()
    model = _tiny_model(frames)
    cfg = GenerationConfig(times=3)
    gen = generate_windows(model, _windows(frames, 6), torch.tensor(LENGTHS), cfg, torch.Generator().manual_seed(0))
    assert gen.shape == (6, 3, 40, 240) and torch.isfinite(gen).all()
    assert torch.equal(gen[4, :, 6:], gen[4, :, 5:6].expand(3, 34, 240))
    assert not torch.equal(gen[4, :, 4], gen[4, :, 5])  # a generated frame, not a held one


# Computed by the generation code before issue 19's change (commit 4bf5637), tiny model above,
# windows of LENGTHS, times 3, 2 candidates, latent_scale 1.5, generator seed 7: per window and
# copy, sum over valid frames t and features f of frame * (0.5..1.5 over t) * (-1..1 over f).
STORED_FINGERPRINT = [
    [582.000777, 582.292032, 585.771656], [178.695437, 180.265367, 179.28445],
    [441.575431, 440.988287, 442.526106], [585.575744, 583.546878, 585.258621],
    [50.231177, 50.865622, 50.053469], [295.268935, 295.69965, 294.874444],
]


def test_same_seed_gives_the_stored_copies():
    frames = _frames()
    model = _tiny_model(frames)
    cfg = GenerationConfig(times=3, candidates=2, latent_scale=1.5)
    out = generate_windows(model, _windows(frames, 6), torch.tensor(LENGTHS), cfg, torch.Generator().manual_seed(7))
    wt = torch.linspace(0.5, 1.5, 40, dtype=torch.float64)
    wf = torch.linspace(-1.0, 1.0, 240, dtype=torch.float64)
    fp = [[float((out[b, k, :n].double() * wt[:n, None] * wf).sum()) for k in range(3)] for b, n in enumerate(LENGTHS)]
    np.testing.assert_allclose(fp, STORED_FINGERPRINT, rtol=1e-6, atol=1e-4)
    # a different seed is a different set of copies (the fingerprint is not blind to the draws)
    other = generate_windows(model, _windows(frames, 6), torch.tensor(LENGTHS), cfg, torch.Generator().manual_seed(8))
    assert float((other[0, 0, :40].double() * wt[:, None] * wf).sum()) != pytest.approx(STORED_FINGERPRINT[0][0], abs=1e-3)


@pytest.mark.skipif(not SHIPPED_PRIOR.exists(), reason="shipped prior models/motion_prior_bandai_ds2.pt not present")
def test_shipped_prior_gives_the_plain_loops_copies():
    model = load_vae(SHIPPED_PRIOR).model
    motions = [swing_motion(n, s) for s, n in enumerate((30, 12, 24, 30, 9))]
    win = torch.zeros(len(motions), 30, 240)
    for r, m in enumerate(motions):
        f = motion_to_frames(m, torch.float32)
        win[r, :len(f)], win[r, len(f):] = f, f[-1]
    lengths = [m.num_frames for m in motions]
    cfg = GenerationConfig(times=4, latent_scale=4.0)
    fast = generate_windows(model, win, torch.tensor(lengths), cfg, torch.Generator().manual_seed(0))
    plain = plain_generate_windows(model, win, torch.tensor(lengths), cfg, torch.Generator().manual_seed(0))
    _assert_same_valid_frames(fast, plain, lengths)


def test_augment_motions_is_deterministic_across_calls():
    motions = [swing_motion(n, s) for s, n in enumerate((70, 25, 50, 12, 44))]
    model = _tiny_model([motion_to_frames(m, torch.float32) for m in motions])
    cfg = GenerationConfig(times=4, window=30, seed=2)
    a = augment_motions(model, motions, 60.0, cfg)
    b = augment_motions(model, motions, 60.0, cfg)
    for xs, ys in zip(a, b):
        for x, y in zip(xs, ys):
            np.testing.assert_array_equal(x.rotations, y.rotations)
