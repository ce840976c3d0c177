"""The environment's reward: tracking error and valve effort, and what ending an episode early costs.

Per control period ``k`` (the action held over ``[t_k, t_k + dt)``)::

    r_k = -(tracking_weight * e_{k+1}^2 + effort_weight * effort_k)

- ``e_{k+1} = angle_ref(t_{k+1}) - angle(t_{k+1})`` (rad): the twin's true
  angle after the period against the scenario's reference (the log's
  ``angle_ref_rad``), not the noisy measured one;
- ``effort_k``: the mean over the valves of ``((u - u_closed) / span)^2``,
  ``u`` the valve voltage applied over the period (V, whatever the action
  mode: in the pressure and residual modes the inner loops compute it),
  ``u_closed`` the valve's closed (mid) voltage and ``span`` the larger of
  ``u_closed`` and ``u_max - u_closed``: 0 with the valves closed, 1 fully
  open one way or the other.

An episode that ends early (the arm at a mechanical stop, or the
simulation diverged) pays ``termination_penalty`` once; by default the
cost of the widest error the stops allow, with the valves fully open, for
each period left: the rewards are negative, so without it ending early
would pay.
"""
from __future__ import annotations

import dataclasses
import functools
from typing import Sequence


@dataclasses.dataclass(frozen=True)
class Reward:
    """The reward's weights and the valve's range (see the module docstring)."""
    tracking_weight: float           # 1/rad^2
    effort_weight: float             # per unit of effort (0..1)
    closed_v: float                  # V
    max_v: float                     # V
    angle_limit_rad: float           # the stops, +/-
    termination_penalty: float | None = None   # None: the rule of the module docstring

    @functools.cached_property
    def span_v(self) -> float:
        return max(self.closed_v, self.max_v - self.closed_v)

    def effort(self, u_v: Sequence[float]) -> float:
        """Mean squared valve opening, 0 (closed) .. 1 (fully open)."""
        c, span = self.closed_v, self.span_v
        e = 0.0
        for u in u_v:
            x = (u - c) / span
            e += x * x
        return e / len(u_v)

    def step(self, error_rad: float, effort: float) -> float:
        """The reward of one control period with squared-opening ``effort`` (:meth:`effort`)."""
        return -(self.tracking_weight * error_rad * error_rad + self.effort_weight * effort)

    @property
    def worst_step(self) -> float:
        """The cost of one period at the widest error the stops allow, valves fully open."""
        return self.tracking_weight * (2.0 * self.angle_limit_rad) ** 2 + self.effort_weight

    def early_end(self, periods_left: int) -> float:
        """What ending the episode with ``periods_left`` control periods to go costs (>= 0)."""
        if self.termination_penalty is not None:
            return self.termination_penalty
        return self.worst_step * periods_left
