"""A ROS 2 parameter file with a section per node, for nodes that share one process.

In one process (snake_container) a ``-p name:=value`` reaches every node that declares the
name, and two nodes declare ``autostart`` (the planner's start of the gait, the driver's
lifecycle); a file keyed by node name gives each node its own values (no rclpy).
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import yaml


def write(path: Path, sections: Mapping[str, Mapping[str, object]]) -> Path:
    """Write ``{node: {name: value}}`` as a parameter file (keys ``/**/<node>``); its path."""
    data = {f'/**/{node}': {'ros__parameters': dict(values)} for node, values in sections.items()
            if values}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path
