"""The paper's platoon manager (section 5, the state machine of its Figure), for libsumo.

Runs every ``manager_period_steps`` steps, in-process, on CACC vehicles only, and only on
the enabled platooning edges (plus the junction-internal edges between them, where a
platoon is kept but never formed).

State machine, as implemented (choices recorded):

- A CACC vehicle that is in no platoon is ``standalone`` (the paper's "leader of a platoon
  of size 1"); it carries no platoon id, so that platoon statistics count real platoons
  (size >= 2) only.
- Join: a standalone CACC vehicle or a platoon leader X on an enabled edge joins the
  platoon of its SUMO leader L (``vehicle.getLeader``: the vehicle ahead on X's lane
  sequence) when L is a CACC vehicle on an enabled edge (or inside a junction, heading to
  one), L is the tail of its platoon or standalone, the gap
  is at most ``join_range_m`` and, when both are on the same edge, their next route edges
  agree. X's whole platoon follows it (platoons merge, the front platoon keeps its id).
  Candidates are processed in vehicle-id order so that runs are deterministic.
- Maintenance: a platoon is walked from the leader; a member stays attached while its SUMO
  leader is the member in front of it within ``join_range_m`` and their next route edges
  agree; otherwise (lane change, route divergence, a vehicle cutting in, falling back) the
  platoon splits there. A member that leaves the enabled edges, arrives or teleports
  leaves the platoon; on an arrival or teleport (:meth:`PlatoonManager.remove`, at once,
  not at the next tick) the members behind it become their own platoon, so a platoon is
  always a contiguous chain. A teleporting vehicle gets its own vType ``cacc`` back at
  once and is managed again (standalone) when it reappears on the network. The first
  remaining piece of size >= 2 keeps the id (a ``platoon_leader_change`` event when its
  head changed), later pieces get new ids (``platoon_split``), pieces of size 1 become
  standalone (``platoon_leave``).
- Parameters: followers get the SUMO vType ``cacc_follower`` (the follower tau/minGap);
  leaders and standalone vehicles the vType ``cacc`` (the ACC parameters). Switching the
  whole vType (``vehicle.setType``) restores every original parameter on leaving and
  avoids SUMO's per-vehicle type copies (``cacc@veh12``).
- Braking relay (the authors used ``slowDown``; off by default, see ``SumoConfig``): when
  a platoon leader decelerates harder than ``relay_braking_m_s2``, each follower gets
  ``slowDown(v + a_leader * period)`` over one manager period. It can only lower a
  follower's speed; the car-following model still keeps it as safe as it can. The relayed
  deceleration is capped at ``relay_max_m_s2`` (the vehicles' decel, 2 m/s^2): SUMO's IDM
  brakes at most ``decel``. The authors' speedFactor 1.5 for followers is not used (it
  lets followers exceed the speed limit).
- Events: ``platoon_join`` (source = platoon id, detail ``role=follower;edge=m1`` and
  ``merge_from=<id>`` when a whole platoon joins; v, gap and edge are the joining member's
  own), ``platoon_leave`` (detail ``reason=edge|arrived|teleport|alone``),
  ``platoon_split`` (veh = head of the new piece, detail ``new=<id>;size=<n>``),
  ``platoon_leader_change`` (veh = new leader, ``old=<veh>``; vehicle ids in details are
  written through ``label``: the run's integer vehicle numbers).
  The manager acts once per period, so a member may be logged up to one period after it
  left the enabled edges.
- Colours: ordinary blue and standalone green come from the vTypes; leaders are set cyan,
  followers white.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

CYAN = (0, 255, 255, 255)
WHITE = (255, 255, 255, 255)
GREEN = (0, 200, 0, 255)


@dataclass(frozen=True)
class VehState:
    """What the manager needs of one CACC vehicle at a tick."""

    edge: str
    lane: str
    leader: str | None
    gap_m: float | None
    v_m_s: float
    a_m_s2: float
    next_edge: str | None


EmitFn = Callable[[float, str, str | None, str, float | None, float | None, str | None], None]


class PlatoonManager:
    """Platoon formation and maintenance over libsumo (see the module docstring)."""

    def __init__(
        self,
        traci: Any,
        enabled_edges: frozenset[str],
        join_range_m: float,
        relay_braking_m_s2: float,
        period_s: float,
        emit: EmitFn,
        relay_max_m_s2: float = 2.0,
        label: Callable[[str], str] = str,
    ) -> None:
        self.traci = traci
        self.enabled = enabled_edges
        self.join_range_m = join_range_m
        self.relay_braking_m_s2 = relay_braking_m_s2
        self.period_s = period_s
        self.relay_max_m_s2 = relay_max_m_s2
        self.emit = emit
        self.label = label
        self.platoons: dict[int, list[str]] = {}
        self.member_of: dict[str, int] = {}
        self.role: dict[str, str] = {}
        self._applied: dict[str, str] = {}
        self._dirty: set[str] = set()  # vehicles whose role may have changed since _apply
        self._next_id = 1

    # --- bookkeeping -------------------------------------------------------------------
    def add(self, veh: str) -> None:
        """A CACC vehicle entered the network (or reappeared after a teleport): standalone,
        with the vType ``cacc`` it departs with (or that :meth:`remove` gave it back)."""
        self.role[veh] = "standalone"
        self._applied[veh] = "standalone"

    def remove(self, t: float, veh: str, reason: str) -> None:
        """A CACC vehicle left the network (``arrived``) or started teleporting (``teleport``).

        The members behind it become their own platoon at once (split events as in
        :meth:`tick`), so platoons stay contiguous. A teleporting follower gets its own vType
        ``cacc`` back (and its colour) at once: it is no longer managed until it reappears
        (``simulation.getEndingTeleportIDList``), when the caller adds it again. The other
        members' new parameters are set by :meth:`apply`, which the caller runs once all of
        a step's arrivals and teleports are removed (an arrived vehicle can no longer be
        touched, and several members may arrive in one step).
        """
        pid = self.member_of.get(veh)
        if pid is not None:
            members = self.platoons[pid]
            i = members.index(veh)
            self.emit(t, "platoon_leave", str(pid), veh, None, None, f"reason={reason}")
            pieces = [p for p in (members[:i], members[i + 1 :]) if p]
            self._reform(t, pid, pieces)
        was = self._applied.pop(veh, None)
        self.role.pop(veh, None)
        self.member_of.pop(veh, None)
        self._dirty.discard(veh)
        if reason == "teleport" and was in ("follower", "leader"):
            if was == "follower":
                self.traci.vehicle.setType(veh, "cacc")
            self.traci.vehicle.setColor(veh, GREEN)

    def _on_enabled(self, s: VehState) -> bool:
        return s.edge in self.enabled or s.edge.startswith(":")

    def _joinable(self, s: VehState) -> bool:
        """A join target: on an enabled edge, or inside a junction towards an enabled edge."""
        if s.edge.startswith(":"):
            return s.next_edge in self.enabled
        return s.edge in self.enabled

    def _new_id(self) -> int:
        pid = self._next_id
        self._next_id += 1
        return pid

    def _set_members(self, pid: int, members: list[str]) -> None:
        self.platoons[pid] = members
        for i, m in enumerate(members):
            self.member_of[m] = pid
            self.role[m] = "leader" if i == 0 else "follower"
            self._dirty.add(m)

    def _make_standalone(self, veh: str) -> None:
        self.member_of.pop(veh, None)
        if veh in self.role:
            self.role[veh] = "standalone"
            self._dirty.add(veh)

    def _reform(self, t: float, pid: int, pieces: list[list[str]]) -> None:
        """Replace platoon ``pid`` by ``pieces`` (in order), emitting the events."""
        old = self.platoons.pop(pid)
        old_leader = old[0]
        for m in old:
            self._make_standalone(m)  # members not in any piece are out of the platoon
        kept = False
        for piece in pieces:
            if len(piece) == 1:
                self._make_standalone(piece[0])
                if piece[0] in old:
                    self.emit(t, "platoon_leave", str(pid), piece[0], None, None, "reason=alone")
                continue
            if not kept:
                kept = True
                self._set_members(pid, piece)
                if piece[0] != old_leader:
                    self.emit(
                        t,
                        "platoon_leader_change",
                        str(pid),
                        piece[0],
                        None,
                        None,
                        f"old={self.label(old_leader)}",
                    )
            else:
                new = self._new_id()
                self._set_members(new, piece)
                self.emit(
                    t,
                    "platoon_split",
                    str(pid),
                    piece[0],
                    None,
                    None,
                    f"new={new};size={len(piece)}",
                )

    # --- the tick ----------------------------------------------------------------------
    def tick(self, t: float, states: Mapping[str, VehState]) -> None:
        """One manager step: maintain, join, apply parameters, relay braking."""
        self._maintain(t, states)
        self._join(t, states)
        self.apply()
        self._relay(states)

    def _maintain(self, t: float, states: Mapping[str, VehState]) -> None:
        for pid in sorted(self.platoons):
            members = self.platoons[pid]
            pieces: list[list[str]] = []
            cur: list[str] = []
            changed = False
            for m in members:
                s = states.get(m)
                if s is None or not self._on_enabled(s):
                    self.emit(t, "platoon_leave", str(pid), m, None, None, "reason=edge")
                    changed = True
                    if cur:
                        pieces.append(cur)
                    cur = []
                    continue
                if cur and self._attached(s, cur[-1], states):
                    cur.append(m)
                    continue
                if cur:
                    pieces.append(cur)
                    changed = True
                elif m != members[0]:
                    changed = True
                cur = [m]
            if cur:
                pieces.append(cur)
            if changed:
                self._reform(t, pid, pieces)

    def _attached(self, s: VehState, front: str, states: Mapping[str, VehState]) -> bool:
        if s.leader != front or s.gap_m is None or s.gap_m > self.join_range_m:
            return False
        f = states[front]
        return not (f.edge == s.edge and f.next_edge != s.next_edge)

    def _join(self, t: float, states: Mapping[str, VehState]) -> None:
        for x in sorted(states):
            s = states[x]
            if s.edge not in self.enabled or x not in self.role:
                continue
            pid_x = self.member_of.get(x)
            if pid_x is not None and self.platoons[pid_x][0] != x:
                continue  # followers do not initiate joins
            lead = s.leader
            if lead is None or lead not in states or lead not in self.role:
                continue
            ls = states[lead]
            if not self._joinable(ls) or not self._attached(s, lead, states):
                continue
            pid_l = self.member_of.get(lead)
            if pid_l is not None and self.platoons[pid_l][-1] != lead:
                continue
            if pid_l is not None and pid_l == pid_x:
                continue
            front = self.platoons[pid_l] if pid_l is not None else [lead]
            back = self.platoons[pid_x] if pid_x is not None else [x]
            if pid_l is not None:
                pid = pid_l
                if pid_x is not None:
                    del self.platoons[pid_x]
                    for m in back:  # each member's own speed, gap and edge
                        ms = states.get(m, s)
                        self.emit(
                            t,
                            "platoon_join",
                            str(pid),
                            m,
                            ms.v_m_s,
                            ms.gap_m,
                            f"role=follower;edge={ms.edge};merge_from={pid_x}",
                        )
                else:
                    self.emit(
                        t,
                        "platoon_join",
                        str(pid),
                        x,
                        s.v_m_s,
                        s.gap_m,
                        f"role=follower;edge={s.edge}",
                    )
            elif pid_x is not None:
                pid = pid_x
                self.emit(
                    t, "platoon_join", str(pid), lead, ls.v_m_s, None, f"role=leader;edge={ls.edge}"
                )
                self.emit(
                    t, "platoon_leader_change", str(pid), lead, None, None, f"old={self.label(x)}"
                )
            else:
                pid = self._new_id()
                self.emit(
                    t, "platoon_join", str(pid), lead, ls.v_m_s, None, f"role=leader;edge={ls.edge}"
                )
                self.emit(
                    t, "platoon_join", str(pid), x, s.v_m_s, s.gap_m, f"role=follower;edge={s.edge}"
                )
            self._set_members(pid, front + back)

    def apply(self) -> None:
        """Set the vType and colour of every vehicle whose role changed since the last call."""
        veh = self.traci.vehicle
        for v in sorted(self._dirty):
            role = self.role.get(v)
            if role is None or self._applied.get(v) == role:
                continue
            was = self._applied.get(v)
            if role == "follower":
                veh.setType(v, "cacc_follower")
                veh.setColor(v, WHITE)
            else:
                if was == "follower":
                    veh.setType(v, "cacc")
                veh.setColor(v, CYAN if role == "leader" else GREEN)
            self._applied[v] = role
        self._dirty.clear()

    def _relay(self, states: Mapping[str, VehState]) -> None:
        if self.relay_braking_m_s2 <= 0:
            return
        for members in self.platoons.values():
            lead = states.get(members[0])
            if lead is None or lead.a_m_s2 >= -self.relay_braking_m_s2:
                continue
            for f in members[1:]:
                fs = states.get(f)
                if fs is None:
                    continue
                a_m_s2 = max(lead.a_m_s2, -self.relay_max_m_s2)
                target = max(0.0, fs.v_m_s + a_m_s2 * self.period_s)
                self.traci.vehicle.slowDown(f, target, self.period_s)

    def platoon_of(self, veh: str) -> tuple[int | None, str | None]:
        """(platoon id, role) of a vehicle for the steps log; (None, None) if not CACC."""
        return self.member_of.get(veh), self.role.get(veh)
