"""Archives crafted by the tests (in tmp_path): FMUs and SSPs that attack the limits."""

from __future__ import annotations

import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def description_bomb(path: Path, megabytes: int = 20) -> Path:
    """The plant FMU with its modelDescription.xml padded by ``megabytes`` MB of XML comments (valid XML, a few
    tens of kB deflated: a 1000-fold expansion; each comment a node of the parsed tree)."""
    with zipfile.ZipFile(ROOT / "dist" / "ContactPlant.fmu") as source, \
            zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as bomb:
        for info in source.infolist():
            data = source.read(info)
            if info.filename == "modelDescription.xml":
                padding = b"<!--x-->" * (megabytes * 125_000)
                data = data.replace(b"</fmiModelDescription>", padding + b"</fmiModelDescription>")
            bomb.writestr(info.filename, data)
    return path
