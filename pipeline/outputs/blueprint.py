"""The layout of the rerun viewer for acclab recordings, built in code (STYLE.md, rerun).

Entity paths (``{root}`` is ``/run/{run_id}``), written by :mod:`pipeline.outputs.viewer`:

micro
    ``{root}/info`` run metadata (TextDocument, static);
    ``{root}/veh/{veh}/x``, ``/v``, ``/a`` position (m), speed (m/s), acceleration (m/s²)
    on the ``sim_time`` timeline (Scalars);
    ``{root}/time_space/veh/{veh}`` the vehicle's whole trajectory as one static line
    strip of points (t s, x m), coloured by vehicle type;
    ``{root}/time_space/now`` every vehicle's (t, x) at the time cursor (Points2D);
    ``{root}/time_space/detector/{source}`` detector crossings as static points (t, x_det);
    ``{root}/time_space/signal`` the stop line x = 0;
    ``{root}/detector/{source}/v``, ``/gap`` speed and gap at each crossing (Scalars drawn
    as markers).
macro
    ``{root}/macro/{rho,V,f}`` the raw field as a static tensor (dims ``x``, ``t``);
    ``{root}/macro/{rho,V,f}/image`` the same field colour-mapped (space up, time right).
SUMO
    ``{root}/map/lanes`` every lane shape of the network (static line strips);
    ``{root}/map/vehicles`` vehicle positions at each time (Points2D), coloured by class
    and platoon role, labelled with the vehicle id.

The 2D views hold a static ``Transform3D(scale=(1, -1, 1))`` on ``{root}/time_space`` and
``{root}/map`` so that the stored values stay the Parquet ones while positions grow
upwards on screen (rerun's 2D y axis points down).
"""

from __future__ import annotations

from collections.abc import Sequence

import rerun.blueprint as rrb


def run_root(run_id: str) -> str:
    """Entity path of everything logged for one run."""
    return f"/run/{run_id}"


def micro_view(
    run_id: str, veh_ids: Sequence[int | str], detectors: Sequence[str]
) -> rrb.Container:
    """Time-space diagram, speeds and accelerations per vehicle, detector crossings."""
    root = run_root(run_id)
    vehs = [f"{root}/veh/{v}" for v in veh_ids]
    dets = [f"{root}/detector/{d}" for d in detectors]
    return rrb.Vertical(
        rrb.Horizontal(
            rrb.TimeSeriesView(
                name=f"{run_id}: x (m)",
                origin=f"{root}/veh",
                contents=[f"{p}/x" for p in vehs],
            ),
            rrb.Spatial2DView(
                name=f"{run_id}: time-space (t s, x m)",
                origin=root,
                contents=[f"{root}/time_space/**"],
            ),
        ),
        rrb.Horizontal(
            rrb.TimeSeriesView(
                name=f"{run_id}: v (m/s)",
                origin=f"{root}/veh",
                contents=[f"{p}/v" for p in vehs],
            ),
            rrb.TimeSeriesView(
                name=f"{run_id}: a (m/s²)",
                origin=f"{root}/veh",
                contents=[f"{p}/a" for p in vehs],
            ),
        ),
        rrb.Horizontal(
            rrb.TimeSeriesView(
                name=f"{run_id}: detector v (m/s)",
                origin=f"{root}/detector",
                contents=[f"{p}/v" for p in dets] or [f"{root}/detector/**"],
            ),
            rrb.TimeSeriesView(
                name=f"{run_id}: detector gap (m)",
                origin=f"{root}/detector",
                contents=[f"{p}/gap" for p in dets] or [f"{root}/detector/**"],
            ),
            rrb.TextDocumentView(name=f"{run_id}: run", origin=f"{root}/info"),
        ),
        row_shares=[3, 2, 2],
    )


def macro_view(run_id: str) -> rrb.Container:
    """Density, speed and flow over (t, x) as images."""
    root = run_root(run_id)
    images = [
        rrb.Spatial2DView(name=f"{run_id}: {q} (t, x)", origin=f"{root}/macro/{q}/image")
        for q in ("rho", "V", "f")
    ]
    return rrb.Vertical(
        rrb.Horizontal(*images),
        rrb.TextDocumentView(name=f"{run_id}: run", origin=f"{root}/info"),
        row_shares=[4, 1],
    )


def sumo_view(run_id: str) -> rrb.Container:
    """The network with the vehicles moving on it."""
    root = run_root(run_id)
    return rrb.Vertical(
        rrb.Spatial2DView(name=f"{run_id}: network", origin=root, contents=[f"{root}/map/**"]),
        rrb.TextDocumentView(name=f"{run_id}: run", origin=f"{root}/info"),
        row_shares=[5, 1],
    )


def side_by_side(columns: Sequence[rrb.Container]) -> rrb.Blueprint:
    """One column per run; every view shares the ``sim_time`` timeline, so runs stay aligned."""
    body: rrb.Container = columns[0] if len(columns) == 1 else rrb.Horizontal(*columns)
    return rrb.Blueprint(
        body,
        rrb.TimePanel(timeline="sim_time"),
        collapse_panels=False,
    )
