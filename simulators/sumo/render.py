"""The files acclab writes for a SUMO run: vehicle types, the route file, the detectors.

Pure functions of the config and scenario (text out); the run writes them into its
temporary directory (:mod:`simulators.sumo.runsetup`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable
from pathlib import Path

from simulators.sumo.config import SumoConfig
from simulators.sumo.scenario import Scenario, Trip

DETECTOR_SETBACK_M = 0.5
# acclab's vType ids (the platoon manager switches between the last two).
ACCLAB_VTYPES = ("ordinary", "acc", "cacc", "cacc_follower")


COLORS = {
    "ordinary": "0,0,255",
    "acc": "0,200,0",
    "cacc": "0,200,0",
    "cacc_follower": "255,255,255",
}


def vtype_xml(config: SumoConfig) -> str:
    cf = config.car_follow_model
    common = (
        f'carFollowModel="{cf}" accel="{config.accel_m_s2}" decel="{config.decel_m_s2}" '
        f'length="{config.length_m}" sigma="0" speedDev="0"'
    )
    if cf == "IDM":
        common += f' delta="{config.idm_delta}"'
    else:
        # EIDM with its driver extras off: no reaction time, no estimation errors, no jerk
        # limit. tPersDrive/tPersEstimate keep their defaults: they only pace the (now zero)
        # errors, and 0 gridlocks SUMO 1.28 (measured: 236 teleports in 10 minutes).
        common += (
            f' delta="{config.idm_delta}" treaction="0" sigmaleader="0" sigmagap="0"'
            ' sigmaerror="0" jerkmax="1000" epsilonacc="0"'
        )
    params = {
        "ordinary": config.ordinary,
        "acc": config.acc,
        "cacc": config.acc,
        "cacc_follower": config.follower,
    }
    base = (
        f'accel="{config.accel_m_s2}" decel="{config.decel_m_s2}" '
        f'length="{config.length_m}" sigma="0" speedDev="0"'
    )
    attrs = dict.fromkeys(params, common)
    if config.equipped_model == "sumo_acc_cacc":
        # SUMO's field-calibrated ACC/CACC (default gains); CACC behind a non-CACC leader
        # uses its ACC law with tauCACCToACC = the ACC time gap.
        attrs["acc"] = f'carFollowModel="ACC" {base}'
        cacc = f'carFollowModel="CACC" {base} tauCACCToACC="{config.acc.tau_s}"'
        attrs["cacc"] = attrs["cacc_follower"] = cacc
    return "\n".join(
        f'  <vType id="{vid}" {attrs[vid]} tau="{p.tau_s}" minGap="{p.min_gap_m}"'
        f' color="{COLORS[vid]}"/>'
        for vid, p in params.items()
    )


def route_xml(config: SumoConfig, trips: Iterable[Trip], classes: dict[str, str]) -> str:
    lines = ["<routes>", vtype_xml(config)]
    for tr in trips:
        lines.append(
            f'  <vehicle id="{tr.veh_id}" type="{classes[tr.veh_id]}" depart="{tr.depart_s:.2f}"'
            ' departLane="best" departSpeed="max">'
        )
        lines.append(f'    <route edges="{" ".join(tr.edges)}"/>')
        lines.append("  </vehicle>")
    lines.append("</routes>")
    return "\n".join(lines) + "\n"


def detector_xml(scenario: Scenario, out_file: Path) -> tuple[str, dict[str, str]]:
    lines = ["<additional>"]
    where: dict[str, str] = {}
    for sig in scenario.signals:
        for lane, length_m in sig.in_lanes:
            det = f"e1_{lane}"
            pos = max(0.0, length_m - DETECTOR_SETBACK_M)
            lines.append(
                f'  <instantInductionLoop id="{det}" lane="{lane}" pos="{pos:.2f}"'
                f' file="{out_file}" friendlyPos="true"/>'
            )
            where[det] = f"tls={sig.tls_id};edge={lane.rsplit('_', 1)[0]};lane={lane}"
    lines.append("</additional>")
    return "\n".join(lines) + "\n", where


def scenario_route_xml(config: SumoConfig, routes_xml: bytes, classes: dict[str, str]) -> bytes:
    """The scenario's own routed demand (every vType, vehicle, person and stop as the
    scenario gives them) with acclab's vTypes added and each equipped vehicle's ``type``
    set to ``acc`` or ``cacc``; nothing else changes."""
    root = ET.fromstring(routes_xml)
    ours = [el for el in ET.fromstring(f"<r>{vtype_xml(config)}</r>") if el.get("id") != "ordinary"]
    for i, el in enumerate(ours):  # before every vehicle
        el.set("vClass", "passenger")
        root.insert(i, el)
    for veh in root.iter("vehicle"):
        cls = classes.get(veh.get("id", ""), "ordinary")
        if cls != "ordinary":
            veh.set("type", cls)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True)
