#!/usr/bin/env python3
"""Writes recordings/rerun-blueprint.rbl: the rerun 0.41 layout `orchestrator view` opens a
recording with (the paper's Figs. 4-8 and u, beside the 3D view following the head).

    target/py/bin/python scripts/rerun-blueprint.py [OUT.rbl]

rerun applies a blueprint to the recordings of the same application id; `orchestrator view`
converts the MCAP with `--application-id pac-cosim`, the id used here. The protobuf channels
arrive in rerun as one struct column per topic (`pac.v1.PlantOutput:message`, ...); each line
reads one field of it through a component mapping with a selector (`.force`, `.state[0]`).
"""
import sys
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb
from rerun.blueprint.encodings import ComponentSourceKind, VisualizerComponentMapping

APPLICATION_ID = "pac-cosim"
PLANT = "pac.v1.PlantOutput:message"
OBSERVER = "pac.v1.ObserverOutput:message"
CONTROLLER = "pac.v1.ControllerOutput:message"
REFERENCE = "pac.v1.Reference:message"

RED, GREEN, BLUE, ORANGE, GREY = (220, 50, 40), (40, 160, 60), (40, 100, 220), (240, 150, 20), (150, 150, 150)


def series(column: str, field: str, name: str, color) -> rrb.Visualizer:
    """A line of field `field` (a selector) of the reflected protobuf column `column`."""
    mapping = VisualizerComponentMapping(
        target="Scalars:scalars",
        source_kind=ComponentSourceKind.SourceComponent,
        source_component=column,
        selector=field,
    )
    return rr.SeriesLines(names=name, colors=[color]).visualizer(mappings=[mapping])


def plot(title: str, lines: dict) -> rrb.TimeSeriesView:
    """A time-series view of exactly the given entities, each with its lines."""
    return rrb.TimeSeriesView(name=title, origin="/", contents=list(lines), overrides=lines)


def with_estimate(title: str, index: int, name: str) -> rrb.TimeSeriesView:
    return plot(title, {
        "/plant/out": [series(PLANT, f".state[{index}]", name, BLUE)],
        "/observer/out": [series(OBSERVER, f".estimate[{index}]", f"{name} estimate", ORANGE)],
    })


def blueprint() -> rrb.Blueprint:
    plots = rrb.Vertical(
        plot("Fig. 4: contact force y and target y_d [N]", {
            "/plant/out": [series(PLANT, ".force", "y", RED)],
            "/reference": [series(REFERENCE, ".target_force", "y_d", GREEN)],
        }),
        with_estimate("Fig. 5: head x1 [m]", 0, "x1"),
        with_estimate("Fig. 6: head velocity x1' [m/s]", 1, "x1'"),
        with_estimate("Fig. 7: frame x2 [m]", 2, "x2"),
        with_estimate("Fig. 8: frame velocity x2' [m/s]", 3, "x2'"),
        plot("Actuation u [N]", {"/controller/out": [series(CONTROLLER, ".actuation", "u", RED)]}),
    )
    view3d = rrb.Spatial3DView(
        name="Pantograph under the line (displacements x10)",
        origin="/",
        contents=["/pantograph/**", "/catenary/**"],
        # The URDF links are posed by /tf in named frames and the line's visuals sit on the root
        # link: the view must be in the `world` frame to draw both.
        spatial_information=rrb.SpatialInformation(target_frame="world"),
        eye_controls=rrb.EyeControls3D(
            position=(-12.0, -14.0, 9.0),
            look_target=(0.0, 0.0, 5.0),
            tracking_entity="/pantograph/visual_geometries/pantograph_head/visual_0",
        ),
    )
    return rrb.Blueprint(
        rrb.Horizontal(plots, view3d, column_shares=[3, 2]),
        rrb.TimePanel(timeline="message_log_time", state="collapsed"),
        collapse_panels=True,
    )


if __name__ == "__main__":
    root = Path(__file__).resolve().parent.parent
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else root / "recordings" / "rerun-blueprint.rbl"
    blueprint().save(APPLICATION_ID, str(out))
    print(f"{out}: rerun blueprint for application id {APPLICATION_ID!r}")
