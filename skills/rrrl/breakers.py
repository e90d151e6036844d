"""Limit-cycle breakers: execution-time rules that end the searches a greedy policy loops in.

A greedy policy maps each state to one action; where the state repeats, so does the action, and
the search can loop until ``k_max`` without further information. On drawn cells (population
seed 5151, env level, greedy, 11 N ceiling) every failure was such a loop:

* **a stall** - the part has entered the bore's mouth (1-1.5 mm deep) but the action keeps
  pressing it sideways, at ~9 N lateral for ~6 N axial, against a wall with friction ~0.9: it
  jams. The same search seats within 8 decisions once the lateral force drops to 3 N (measured,
  cell 46: part Ø 12 mm, friction 0.92). **Stall relief**: when the TCP has moved less than
  ``stall_move_m`` laterally and ``stall_move_m`` in depth over the last ``stall_window``
  decisions, the lateral force of the next ``relief_decisions`` actions is scaled by
  ``relief_fraction`` (the axial force is kept), so friction no longer holds the part.
  **Push tabu**: a stall can outlast its relief: one action repeated for a hundred decisions
  and more, the part creeping a few hundredths of a millimetre per decision on the holder's top
  under the relieved lateral force (measured, tree level: population 24680 cell 6 t4, Ø 15.1 mm,
  friction 0.88, seated at decision ~170; population 31415 cell 29 t0, Ø 19.6 mm, ~280
  decisions of one action). With ``push_reliefs`` > 0, once stall relief has been judged that
  many times in a row without a move while the RL action stayed the same, that action is barred
  for ``tabu_decisions`` decisions (the next-highest Q-value's instead), like the exit tabu.
* **an exit loop** - the policy pushes the TCP out of the α region in a wrong direction, π_H
  brings it back, and the policy pushes it out again the same way. **Exit tabu**: once π_H has
  acted, the RL action that last acted before it (the one that left the region) is not taken
  for the next ``tabu_decisions`` decisions; the action with the next-highest Q-value is.
  **Exit rotation**: each time π_H takes over from the policy, the policy's view of the task
  frame turns by a quarter turn about the insertion axis: it is given the state rotated into
  that frame and its action is rotated back, so a policy that heads one way when the wrench
  says little heads the next quadrant's way after each exit (the cell is symmetric about the
  bore's axis; the action set must be closed under the quarter turn, as the paper's is).

* **a dither** - the policy alternates a few actions in a fixed pattern (e.g. 2 2 1 1, or 1 2:
  opposite laterals) on the holder's top, the part creeping a fraction of a millimetre per cycle
  inside the region, neither exiting nor stalling (measured: population 8181 cell 14, Ø 14.3 mm,
  and 91, env level). **Cycle tabu**: when the last executed RL actions repeat a pattern of
  period 2 to ``cycle_period`` for two full periods (and at least :data:`CYCLE_MIN_DECISIONS`
  decisions), the pattern's actions are barred for ``cycle_decisions`` decisions (the
  next-highest Q-value's instead), like the exit tabu; a pattern of every action bars only the
  one it would take next.

  With ``home_return_m`` (:class:`~tendtree.skills.rrrl.insertion.RRRLInsertion`), π_H goes on
  until the TCP is back near the DFP's axis instead of handing back at the region's edge.

All are execution settings (:class:`~tendtree.skills.rrrl.insertion.RRRLConfig` fields, off by
default: the law the policies were trained with); the RRRL leaf turns them on
(:func:`tendtree.behaviours.rrrl_insert.leaf_search_config`). They use the TCP pose and the
policy's Q-values, the same on every robot.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from tendtree.skills.errors import ConfigError


class StallRelief:
    """Decides, decision by decision, whether the action's lateral force is relieved.

    Args:
        window: decisions over which a stall is judged (0: never relieve; else >= 2).
        move_m: a stall moved less than this laterally and in depth over the window [m].
        fraction: factor of the lateral force while relieved, in [0, 1].
        decisions: decisions each relief lasts.
    """

    def __init__(self, window: int, move_m: float, fraction: float, decisions: int) -> None:
        if int(window) == 1 or int(window) < 0:
            raise ConfigError(f"stall relief: window must be 0 (off) or >= 2, got {window}")
        self.window = int(window)
        self.move_m = float(move_m)
        self.fraction = float(fraction)
        self.decisions = int(decisions)
        self._poses: deque[np.ndarray] = deque(maxlen=max(1, self.window + 1))
        self._left = 0
        self.reliefs = 0  # stalls detected so far
        self.streak = 0  # stalls detected in a row (no judgement found a move in between)

    def update(self, lateral_m: np.ndarray, depth_m: float) -> float:
        """Record this decision's TCP position; the lateral force factor for its action.

        Args:
            lateral_m: the TCP's offset from the DFP in the tool plane (3,) [m].
            depth_m: the insertion depth estimate [m].

        Returns:
            ``fraction`` while a relief lasts (starting now if a stall was just detected), else 1.
        """
        p = np.r_[np.asarray(lateral_m, dtype=np.float64), float(depth_m)]
        self._poses.append(p)
        if self.window <= 0:
            return 1.0
        if self._left > 0:
            self._left -= 1
            return self.fraction
        if len(self._poses) <= self.window:
            return 1.0
        # judged against the poses window and window - 1 decisions ago: a 2-cycle is still
        # at one of them (same phase)
        still = any(
            np.linalg.norm(p[:3] - then[:3]) < self.move_m and p[3] - then[3] < self.move_m
            for then in (self._poses[0], self._poses[1])
        )
        if still:
            self.reliefs += 1
            self.streak += 1
            self._left = self.decisions - 1
            return self.fraction
        self.streak = 0
        return 1.0


class PushTabu:
    """Finds one RL action pushed through a stall that its relief does not end.

    Args:
        reliefs: stall judgements in a row (:attr:`StallRelief.streak`) that make a push
            (0: never).
        relief_decisions: decisions each relief lasts; a push is also at least
            ``reliefs × relief_decisions`` decisions of the same executed action.
    """

    def __init__(self, reliefs: int, relief_decisions: int) -> None:
        if int(reliefs) < 0:
            raise ConfigError(f"push tabu: reliefs must be >= 0 (0 = off), got {reliefs}")
        self.reliefs = int(reliefs)
        self.min_decisions = self.reliefs * int(relief_decisions)
        self._action: int | None = None  # the last executed RL action
        self._run = 0  # decisions in a row that executed it
        self.pushes = 0  # pushes found so far

    def record(self, action: int | None) -> None:
        """Record a decision's executed action (None: π_H acted, which ends any push)."""
        if action is not None and action == self._action:
            self._run += 1
        else:
            self._action = action
            self._run = 0 if action is None else 1

    def pushed(self, stall: StallRelief) -> int | None:
        """The action being pushed through ``stall``'s reliefs, or None. A push found restarts
        the stall's streak, so the next push must build up anew."""
        if self.reliefs <= 0 or self._action is None or stall.streak < self.reliefs:
            return None
        if self._run < self.min_decisions:
            return None
        stall.streak = 0
        self.pushes += 1
        return self._action


#: A repeating pattern counts as a dither once it has lasted this many decisions at least (two
#: periods of a 2-cycle are only 4 decisions: too few to tell a dither from a search).
CYCLE_MIN_DECISIONS = 6


class CycleDetector:
    """Finds a repeating pattern in the executed RL actions.

    Args:
        max_period: longest period looked for (0: never; else >= 2).
    """

    def __init__(self, max_period: int) -> None:
        if int(max_period) == 1 or int(max_period) < 0:
            raise ConfigError(f"cycle tabu: period must be 0 (off) or >= 2, got {max_period}")
        self.max_period = int(max_period)
        self._acts: deque[int] = deque(maxlen=max(CYCLE_MIN_DECISIONS, 2 * self.max_period))
        self.cycles = 0  # dithers detected so far

    def record(self, action: int | None) -> None:
        """Record a decision's executed action (None: π_H acted, which ends any pattern)."""
        if action is None:
            self._acts.clear()
        else:
            self._acts.append(int(action))

    def pattern(self) -> tuple[int, ...] | None:
        """The repeating pattern the last actions form, oldest first (then the history is
        cleared, so the next dither must build up anew), or None."""
        if self.max_period <= 0:
            return None
        acts = list(self._acts)
        for p in range(2, self.max_period + 1):
            n = max(CYCLE_MIN_DECISIONS, 2 * p)
            if len(acts) < n:
                continue
            tail = acts[-n:]
            if len(set(tail)) >= 2 and all(tail[i] == tail[i - p] for i in range(p, n)):
                self.cycles += 1
                self._acts.clear()
                return tuple(tail[-p:])
        return None


class ExitTabu:
    """Keeps the greedy policy from repeating the action that left the α region.

    Args:
        decisions: an exit's action stays barred until this many decisions after π_H's last
            one, that decision included (0: never bar).
        n_actions: size of the action set.
    """

    def __init__(self, decisions: int, n_actions: int) -> None:
        self.decisions = int(decisions)
        self.n_actions = int(n_actions)
        self._until = np.zeros(self.n_actions, dtype=np.int64)  # barred while k < _until[a]
        self._last_rl: int | None = None
        self.overrides = 0  # decisions whose action a bar (exit or cycle tabu) changed

    def bar(self, actions: tuple[int, ...], until: int) -> None:
        """Bar ``actions`` while the decision's number is below ``until`` (the cycle tabu)."""
        for a in actions:
            self._until[int(a)] = max(int(self._until[int(a)]), int(until))

    def choose(self, k: int, alpha: int, q_values: np.ndarray | None, proposed: int) -> int:
        """The action to execute at decision ``k`` (from 1).

        Args:
            k: the decision's number.
            alpha: the α guard now (0: π_H acts and bars the last RL action).
            q_values: the policy's Q-values (n_actions,), or None (then ``proposed`` stands).
            proposed: the policy's greedy action.
        """
        if q_values is None:
            return int(proposed)
        if alpha == 0:
            if self._last_rl is not None and self.decisions > 0:
                self._until[self._last_rl] = k + self.decisions
            return int(proposed)
        q = np.asarray(q_values, dtype=np.float64)
        barred = self._until > k
        a = int(proposed)
        if barred[a] and not barred.all():
            a = int(np.argmax(np.where(barred, -np.inf, q)))
            self.overrides += 1
        self._last_rl = a
        return a


def _quarter_turn(xy: np.ndarray, turns: int) -> np.ndarray:
    """``xy`` (..., 2) turned by ``turns`` quarter turns about z (counter-clockwise)."""
    out = np.asarray(xy, dtype=np.float64).copy()
    for _ in range(turns % 4):
        out = np.stack([-out[..., 1], out[..., 0]], axis=-1)
    return out


class ExitRotation:
    """Turns the policy's view of the task frame by a quarter turn at each exit from the region.

    Args:
        enabled: False: the identity.
        wrenches: the action set's unit wrenches (n_actions, 6); ConfigError if it is not
            closed under a quarter turn about z.
        lateral_channels: indices of further (x, y) state pairs to turn (the lateral
            displacement of ``'wrench+lateral'``).
    """

    def __init__(
        self, enabled: bool, wrenches: np.ndarray, lateral_channels: tuple[int, ...] = ()
    ) -> None:
        self.enabled = bool(enabled)
        w = np.asarray(wrenches, dtype=np.float64)
        self._pairs = (
            (0, 1),
            (3, 4),
            *(tuple(lateral_channels[i : i + 2]) for i in range(0, len(lateral_channels), 2)),
        )
        # _perm[a] = the index of action a turned by one quarter turn
        perm = []
        for row in w:
            turned = row.copy()
            turned[:2] = _quarter_turn(row[:2], 1)
            turned[3:5] = _quarter_turn(row[3:5], 1)
            match = np.flatnonzero(np.all(np.isclose(w, turned), axis=1))
            if match.size != 1:
                if self.enabled:
                    raise ConfigError(
                        "exit rotation needs an action set closed under a quarter turn about z"
                    )
                perm = list(range(len(w)))
                break
            perm.append(int(match[0]))
        self._perm = np.asarray(perm, dtype=np.int64)
        self.turns = 0
        self._rl_acted = False

    def view(self, state: np.ndarray) -> np.ndarray:
        """``state`` as the policy sees it: rotated by -turns quarter turns."""
        s = np.asarray(state, dtype=np.float64).copy()
        if not self.enabled or self.turns % 4 == 0:
            return s
        for i, j in self._pairs:
            s[[i, j]] = _quarter_turn(s[[i, j]], -self.turns)
        return s

    def to_task(self, q_view: np.ndarray) -> np.ndarray:
        """Q-values of the task frame's actions from those of the policy's view."""
        q = np.asarray(q_view, dtype=np.float64)
        if not self.enabled or self.turns % 4 == 0:
            return q.copy()
        perm = np.arange(len(q))
        for _ in range(self.turns % 4):
            perm = self._perm[perm]
        out = np.empty_like(q)
        out[perm] = q  # the view's action a is the task's action perm[a]
        return out

    def observe(self, alpha: int) -> None:
        """Record a decision's α: an RL decision followed by π_H is an exit (one more turn)."""
        if not self.enabled:
            return
        if alpha == 0 and self._rl_acted:
            self.turns += 1
        self._rl_acted = alpha == 1
