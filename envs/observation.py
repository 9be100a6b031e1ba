"""The observation layout shared by the env, the baselines and the learned agents.

One flat ``Box`` in physical units, for preview length N_p and history h::

    index                      name              unit   meaning
    0                          force_error       N      e(k) = f(k) - f_d (measured minus desired)
    1 ... N_p                  preview           N      x_p(k+1) ... x_p(k+N_p), Yong eq. (2)
    N_p+1 ... N_p+h            past_force_error  N      e(k-1) ... e(k-h)
    N_p+h+1 ... N_p+2h         past_command      m/s    v_n(k-1) ... v_n(k-h) (after clipping)
    N_p+2h+1                   tangential_speed  m/s    v_d

Sign convention: e > 0 means pressing too hard (the paper writes f_e = f_d - f = -e). The preview
x_p(k+i) = K_t (p(c) - p(c + i v_d T t)) is the force error the workpiece alone would cause i steps
ahead, relative to the current contact (p: the static engagement, c: the tool centre). The env
argument ``preview_model`` says which tangent t filled it (docs/design.md §2): ``"geometry"`` (default, Yong
eq. 2: the true edge tangent at the contact, so the contour's own geometry; 0 on a straight edge) or
``"path"`` (the force-estimated frame's tangent, the tool's own commanded path; it also shows the
friction drift). The layout is the same for both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

#: Force-error observations saturate at +- this (N): the wrist sensor's range.
FORCE_BOUND_N = 200.0
#: Slack (N) on the preview bound for floating-point rounding of positions.
PREVIEW_ROUNDING_N = 1e-3


@dataclass(frozen=True)
class ObservationLayout:
    """Index slices of the observation vector."""

    preview_steps: int
    history: int

    @property
    def size(self) -> int:
        """Length of the observation vector."""
        return 2 + self.preview_steps + 2 * self.history

    @property
    def slices(self) -> dict[str, slice]:
        """Name -> slice of every part."""
        n, h = self.preview_steps, self.history
        return {
            "force_error": slice(0, 1),
            "preview": slice(1, 1 + n),
            "past_force_error": slice(1 + n, 1 + n + h),
            "past_command": slice(1 + n + h, 1 + n + 2 * h),
            "tangential_speed": slice(1 + n + 2 * h, 2 + n + 2 * h),
        }

    def split(self, observation: np.ndarray) -> dict[str, np.ndarray]:
        """Split an observation (or a batch, last axis) into its named parts."""
        observation = np.asarray(observation)
        if observation.shape[-1] != self.size:
            raise ValueError(
                f"observation: expected last dimension {self.size} (preview_steps={self.preview_steps}, "
                f"history={self.history}), got shape {observation.shape}"
            )
        return {name: observation[..., sl] for name, sl in self.slices.items()}

    def space(self, stiffness: float, max_speed: float, period: float, max_normal_speed: float) -> spaces.Box:
        """The observation ``Box``; the preview bound is K_t times the farthest preview distance."""
        n, h = self.preview_steps, self.history
        preview_bound = stiffness * n * max_speed * period * (1.0 + 1e-6) + PREVIEW_ROUNDING_N
        high = np.concatenate(
            [
                [FORCE_BOUND_N],
                np.full(n, preview_bound),
                np.full(h, FORCE_BOUND_N),
                np.full(h, max_normal_speed),
                [max_speed * (1.0 + 1e-6)],
            ]
        )
        low = -high
        low[-1] = 0.0
        return spaces.Box(low=low.astype(np.float32), high=high.astype(np.float32), dtype=np.float32)


def split_observation(observation: np.ndarray, preview_steps: int, history: int) -> dict[str, np.ndarray]:
    """Split an observation into its named parts (see :class:`ObservationLayout`).

    The ``"preview"`` part is the window of the env's ``preview_model`` (``env.unwrapped.config``): the
    geometry window by default, the path window with ``preview_model="path"``.
    """
    return ObservationLayout(preview_steps, history).split(observation)
