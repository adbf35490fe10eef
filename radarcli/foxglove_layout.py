"""The Foxglove layout for a ``radarcli process`` MCAP output (``radarcli foxglove-layout``).

Three panels: an Image panel on the colour image (``/radar/image``); a 3D panel seen from
above in frame ``radar`` with the bird's-eye grid (``/radar/grid``, turbo over its uint8
levels: the image's colours), the targets (``/radar/targets/points``, coloured by SNR), the
ground truth (``/ground_truth/scene``) and the confirmed tracks (``/radar/tracks/scene``);
and a Plot of the targets per cycle (``/radar/targets.target_count``).
Foxglove: Layouts, Import from file. :func:`layout` is pure: a JSON-able dict.
"""

from __future__ import annotations

from typing import Any

IMAGE_PANEL = "Image!radarcli-image"
SCENE_PANEL = "3D!radarcli-birdseye"
PLOT_PANEL = "Plot!radarcli-targets"

#: The 3D panel's topics and their settings.
SCENE_TOPICS: dict[str, dict[str, Any]] = {
    "/radar/grid": {
        "visible": True,
        "colorMode": "colormap",
        "colorField": "level",
        "colorMap": "turbo",
        "minValue": 0,
        "maxValue": 255,
        "frameLocked": True,
    },
    "/radar/targets/points": {
        "visible": True,
        "pointSize": 8,
        "pointShape": "circle",
        "colorMode": "colormap",
        "colorMap": "turbo",
        "colorField": "snr",
    },
    "/ground_truth/scene": {"visible": True},
    "/radar/tracks/scene": {"visible": True},
}


def layout(view_distance_m: float = 120.0) -> dict[str, Any]:
    """The layout: Image and Plot on the left, the 3D panel on the right, its camera
    ``view_distance_m`` above the radar's range looking down (x up the screen)."""
    return {
        "configById": {
            IMAGE_PANEL: {
                "imageMode": {"imageTopic": "/radar/image"},
                "cameraTopic": "/radar/image",
                "enabledMarkerTopics": [],
                "mode": "fit",
                "smooth": False,
                "flipHorizontal": False,
                "flipVertical": False,
                "rotation": 0,
            },
            SCENE_PANEL: {
                "followTf": "radar",
                "followMode": "follow-pose",
                "cameraState": {
                    "perspective": False,
                    "distance": view_distance_m,
                    "phi": 0.0,
                    "thetaOffset": 90.0,
                    "targetOffset": [0.5 * view_distance_m, 0.0, 0.0],
                    "target": [0.0, 0.0, 0.0],
                    "targetOrientation": [0.0, 0.0, 0.0, 1.0],
                    "fovy": 45.0,
                    "near": 0.5,
                    "far": 5000.0,
                },
                "scene": {"enableStats": False},
                "layers": {
                    "grid": {
                        "layerId": "foxglove.Grid",
                        "visible": False,
                        "frameId": "radar",
                        "size": 200,
                        "divisions": 20,
                    }
                },
                "topics": SCENE_TOPICS,
                "transforms": {},
            },
            PLOT_PANEL: {
                "title": "targets per cycle",
                "paths": [
                    {
                        "value": "/radar/targets.target_count",
                        "enabled": True,
                        "timestampMethod": "receiveTime",
                        "label": "targets",
                    }
                ],
                "showLegend": True,
                "legendDisplay": "floating",
                "showXAxisLabels": True,
                "showYAxisLabels": True,
                "isSynced": True,
                "xAxisVal": "timestamp",
            },
        },
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": {
            "direction": "row",
            "first": {
                "direction": "column",
                "first": IMAGE_PANEL,
                "second": PLOT_PANEL,
                "splitPercentage": 70,
            },
            "second": SCENE_PANEL,
            "splitPercentage": 45,
        },
    }
